/* kb_loads_synth.c - the SYNTHETIC stand-in load cycles of LOADS.md.
 *
 * These are not measured data. They are shaped after published peaks
 * (Bergmann 2014, Kutzner 2010, the seed paper's medial/lateral split) so
 * that the machinery can run without the OrthoLoad files, which cannot be
 * shipped; no validation claim may be made from them.
 *
 * Recipe (docs/loads.md repeats it; body weight BW = 981 N, 100 kg):
 *   Curves are given by knots (u, value) over the cycle fraction u = 0..1
 *   and joined by half-cosine segments, value = v0 + (v1 - v0)(1 - cos(pi t))/2,
 *   so every curve is C1 and every knot is an exact extremum.
 *   - knee bend (5 s): flexion 0 -> 98 -> 0 deg (= 98 sin^2(pi u)); resultant
 *     R = 1.07 BW + (3400 N - 1.07 BW)(flexion/98)^1.5: 1050 N in stance,
 *     3400 N at 98 deg.
 *   - sit down (4 s): flexion 0 (u <= 0.05) -> 95 deg (u = 0.60), then seated;
 *     R 1.07 BW -> 3370 N at u = 0.484 (flexion 85.0 deg, before seat
 *     contact) -> 0.2 BW at u = 0.604 and seated after.
 *   - stand up (4 s): seated at 95 deg until u = 0.40, to 0 deg at u = 0.95;
 *     R 0.2 BW until u = 0.376 -> 3600 N at u = 0.496 (flexion 88.0 deg,
 *     seat-off) -> 1.07 BW at u = 0.95.
 *   - walking (1.1 s, no patella): flexion knots 0, 18 (u 0.15), 2 (0.40),
 *     65 (0.72), 0; R knots 300, 2550 (0.16), 1750 (0.30), 2350 (0.47),
 *     350 (0.62), 250 (0.80), 300 N: peak 260 %BW (published 261).
 *   - stairs up (1.4 s): flexion 62, 2 (0.62), 95 (0.82), 62 deg; R 400,
 *     3090 (0.20), 2100 (0.38), 2700 (0.52), 300 (0.68), 400 N: peak 315 %BW
 *     (published 316).
 *   - stairs down (1.3 s): flexion 2, 90 (0.62), 2 deg; R 500, 3380 (0.14),
 *     2100 (0.30), 2900 (0.50), 300 (0.66), 500 N: peak 345 %BW (published 346).
 *   Components of the force ON THE TRAY (+x lateral, +y anterior, +z superior):
 *     |Fz| = R / sqrt(1 + a^2 + b^2), Fz = -|Fz| (compression),
 *     Fx = -a |Fz| with a = 0.04 (medially directed shear),
 *     Fy = -b |Fz| with b = 0.03 + 0.04 min(flexion/100, 1) (posteriorly
 *     directed: the femur pushes the tray back against the tendon's pull).
 *   Moments about the origin (lowest point of the insert, contact at z = 0),
 *   M = sum r x F of the condylar contact forces:
 *     medial share of the compression s = clamp(0.5 + (75 - flexion) 0.1/23,
 *     0.34, 0.66): medial dominant below 75 deg, lateral above, 40 % at 98 deg;
 *     medial contact at x = -d, lateral at x = +d, d = 22 mm (half condylar
 *     distance). My = z Fx - x Fz = -(-d) s Fz - d (1 - s) Fz = d Fz (2 s - 1):
 *     with Fz < 0, medial dominance (s > 0.5) gives My < 0 and lateral
 *     dominance My > 0; My changes sign at 75 deg flexion.
 *     Mx = y Fz - z Fy = y_cp Fz with the centre of pressure at
 *     y_cp = 1 - 0.05 flexion mm (moves posterior with flexion).
 *     Mz = 1e-3 m * R * (0.25 + 0.75 flexion/100): an assumed few Nm,
 *     positive (femur rotating inwards).
 *   Resulting ranges stay inside Kutzner's (frontal -2.91..+1.61 %BW m,
 *   sagittal -0.44..+3.16 %BW m). */
#define _XOPEN_SOURCE 700
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_loads_internal.h"
#include "kb_util.h"

#define BW_N 981.0
#define STANCE_N (1.07 * BW_N)
#define SEATED_N (0.2 * BW_N)
#define HALF_CONDYLAR_M 0.022
#define MAX_KNOTS 8

typedef struct knot {
    double u, v;
} knot;

typedef struct recipe {
    double duration_s;
    knot flexion[MAX_KNOTS];
    int n_flexion;
    knot force[MAX_KNOTS]; /* resultant in N; n_force = 0: the knee-bend law */
    int n_force;
    const char *description;
} recipe;

static const recipe recipes[KB_CYCLE_COUNT] = {
    [KB_CYCLE_KNEEBEND] = {5.0, {{0, 0}, {0.5, 98}, {1, 0}}, 3, {{0, 0}}, 0,
                           "knee bend: flexion 0 -> 98 -> 0 deg (98 sin^2(pi u)); resultant "
                           "1.07 BW + (3400 N - 1.07 BW)(flexion/98)^1.5"},
    [KB_CYCLE_SITDOWN] = {4.0, {{0, 0}, {0.05, 0}, {0.60, 95}, {1, 95}}, 4,
                          {{0, STANCE_N}, {0.05, STANCE_N}, {0.484, 3370}, {0.604, SEATED_N},
                           {1, SEATED_N}},
                          5,
                          "sit down: flexion 0 -> 95 deg; resultant 1.07 BW -> 3370 N at 85 deg "
                          "before seat contact -> seated 0.2 BW"},
    [KB_CYCLE_STANDUP] = {4.0, {{0, 95}, {0.40, 95}, {0.95, 0}, {1, 0}}, 4,
                          {{0, SEATED_N}, {0.376, SEATED_N}, {0.496, 3600}, {0.95, STANCE_N},
                           {1, STANCE_N}},
                          5,
                          "stand up: seated 0.2 BW at 95 deg -> 3600 N at seat-off (88 deg) -> "
                          "stance 1.07 BW at 0 deg"},
    [KB_CYCLE_WALKING] = {1.1, {{0, 0}, {0.15, 18}, {0.40, 2}, {0.72, 65}, {1, 0}}, 5,
                          {{0, 300}, {0.16, 2550}, {0.30, 1750}, {0.47, 2350}, {0.62, 350},
                           {0.80, 250}, {1, 300}},
                          7,
                          "walking (no-patella model): flexion 0-65 deg; resultant peaks 2550 N "
                          "(260 %BW; published 261 %BW)"},
    [KB_CYCLE_STAIRSUP] = {1.4, {{0, 62}, {0.62, 2}, {0.82, 95}, {1, 62}}, 4,
                           {{0, 400}, {0.20, 3090}, {0.38, 2100}, {0.52, 2700}, {0.68, 300},
                            {1, 400}},
                           6,
                           "stairs up (no-patella model): flexion 2-95 deg; resultant peaks "
                           "3090 N (315 %BW; published 316 %BW)"},
    [KB_CYCLE_STAIRSDOWN] = {1.3, {{0, 2}, {0.62, 90}, {1, 2}}, 3,
                             {{0, 500}, {0.14, 3380}, {0.30, 2100}, {0.50, 2900}, {0.66, 300},
                              {1, 500}},
                             6,
                             "stairs down (no-patella model): flexion 2-90 deg; resultant peaks "
                             "3380 N (345 %BW; published 346 %BW)"},
};

/* Half-cosine interpolation through the knots (zero slope at each knot). */
static double knots_at(const knot *k, int n, double u)
{
    if (u <= k[0].u)
        return k[0].v;
    for (int j = 0; j + 1 < n; j++) {
        if (u <= k[j + 1].u) {
            double t = (u - k[j].u) / (k[j + 1].u - k[j].u);
            return k[j].v + (k[j + 1].v - k[j].v) * 0.5 * (1.0 - cos(M_PI * t));
        }
    }
    return k[n - 1].v;
}

/* The sample at flexion (deg) with resultant R (N): force on the tray and
 * moments about the origin, see the recipe in the file comment. */
static void components(double flexion, double R, double F[3], double M[3])
{
    double a = 0.04;
    double b = 0.03 + 0.04 * fmin(fmax(flexion, 0.0) / 100.0, 1.0);
    double axial = R / sqrt(1.0 + a * a + b * b);
    F[0] = -a * axial;
    F[1] = -b * axial;
    F[2] = -axial;
    double s = fmin(fmax(0.5 + (75.0 - flexion) * 0.1 / 23.0, 0.34), 0.66);
    double y_cp_m = (1.0 - 0.05 * flexion) * 1e-3;
    M[0] = y_cp_m * F[2];
    M[1] = HALF_CONDYLAR_M * F[2] * (2.0 * s - 1.0);
    M[2] = 1e-3 * R * (0.25 + 0.75 * flexion / 100.0);
}

int kb_load_cycle_synth(kb_cycle_kind kind, size_t n_samples, kb_load_cycle *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    KB_CHECK(err, (int)kind >= 0 && kind < KB_CYCLE_COUNT, KB_EINPUT,
             "synthetic load cycle: unknown cycle kind %d", (int)kind);
    KB_CHECK(err, n_samples >= 2, KB_EINPUT,
             "synthetic load cycle '%s': %zu samples requested: at least 2 are needed",
             kb_cycle_name(kind), n_samples);
    const recipe *r = &recipes[kind];
    KB_CHECK(err, r->duration_s > 0 && r->n_flexion >= 2, KB_EFAIL,
             "synthetic load cycle '%s': no recipe (a cycle of core/kb_cycles.h needs one in "
             "solver/loads/kb_loads_synth.c)",
             kb_cycle_name(kind));
    KB_CALL(kb__load_cycle_alloc(out, n_samples, err));
    for (size_t i = 0; i < n_samples; i++) {
        double u = (double)i / (double)(n_samples - 1);
        double flexion = knots_at(r->flexion, r->n_flexion, u);
        double R = r->n_force
                       ? knots_at(r->force, r->n_force, u)
                       : STANCE_N + (3400.0 - STANCE_N) * pow(fmax(flexion, 0.0) / 98.0, 1.5);
        out->time_s[i] = r->duration_s * u;
        out->cycle_pct[i] = 100.0 * u;
        out->flexion_deg[i] = flexion;
        components(flexion, R, out->force_N + 3 * i, out->moment_Nm + 3 * i);
    }
    snprintf(out->name, sizeof out->name, "%s", kb_cycle_name(kind));
    snprintf(out->source, sizeof out->source, "built-in synthetic");
    snprintf(out->provenance, sizeof out->provenance,
             "%s; kneebench synthetic recipe 1 (solver/loads/kb_loads_synth.c, docs/loads.md), shaped "
             "after Bergmann 2014 and Kutzner 2010 published peaks; shear 3-8 %% of the axial "
             "force; My from a medial/lateral split with a 22 mm half condylar distance",
             r->description);
    out->synthetic = 1;
    out->body_weight_N = BW_N;
    uint64_t h = KB_HASH64_SEED;
    h = kb_hash64(out->flexion_deg, n_samples * sizeof(double), h);
    h = kb_hash64(out->force_N, 3 * n_samples * sizeof(double), h);
    h = kb_hash64(out->moment_Nm, 3 * n_samples * sizeof(double), h);
    out->source_hash = h;
    return KB_OK;
}

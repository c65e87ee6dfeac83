/* kb_geometry_parametric.c - the parametric femoral articular surface: its
 * coronal profile, sagittal reference curve and exact signed distance. */
#include <math.h>
#include <string.h>

#include "kb_geometry_internal.h"

static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static int init_profile(const kb_parametric_design *d, kb__profile *p, kb_error *err)
{
    KB_CHECK(err, d->sulcus_angle_deg > 90.0 && d->sulcus_angle_deg < 180.0, KB_EINPUT,
             "design.parametric.sulcus_angle_deg: value %g: expected in (90, 180) deg",
             d->sulcus_angle_deg);
    KB_CHECK(err, d->coronal_radius_mm > 0 && d->condyle_spacing_mm > 0 && d->condyle_width_mm > 0,
             KB_EINPUT, "design.parametric: coronal_radius_mm, condyle_spacing_mm and "
             "condyle_width_mm must be positive (got %g, %g, %g)", d->coronal_radius_mm,
             d->condyle_spacing_mm, d->condyle_width_mm);
    KB_CHECK(err, d->condyle_width_mm / 2 < d->coronal_radius_mm * 0.95, KB_EINPUT,
             "design.parametric.condyle_width_mm: value %g: expected below 1.9 x "
             "coronal_radius_mm (%g) so the condyle arc does not turn vertical",
             d->condyle_width_mm, d->coronal_radius_mm);
    p->D = d->groove_depth_mm;
    p->Rc = d->coronal_radius_mm;
    p->xc = d->condyle_spacing_mm / 2;
    p->X = p->xc + d->condyle_width_mm / 2;
    p->alpha = (180.0 - d->sulcus_angle_deg) / 2 * KB__DEG;
    double ca = cos(p->alpha), sa = sin(p->alpha), ta = tan(p->alpha);
    /* Tangency of the facet with both arcs:
     * D = (Rc + Rg)(1 - cos a) + tan a (xc - (Rc + Rg) sin a), solved for Rg. */
    double rg = (p->Rc * (1 - ca) + ta * (p->xc - p->Rc * sa) - p->D) * ca / (1 - ca);
    double d_max = p->Rc * (1 - ca) + ta * (p->xc - p->Rc * sa);
    double d_min = p->xc / sa * (1 - ca);
    KB_CHECK(err, rg > 0.5, KB_EINPUT,
             "design.parametric.groove_depth_mm: value %g: too deep for sulcus_angle_deg %g, "
             "condyle_spacing_mm %g and coronal_radius_mm %g: expected below %.3g mm (the "
             "groove-bottom radius would be %.3g mm)", p->D, d->sulcus_angle_deg,
             d->condyle_spacing_mm, p->Rc, d_max, rg);
    p->Rg = rg;
    double facet = (p->xc - (p->Rc + rg) * sa) / ca;
    KB_CHECK(err, facet >= 0, KB_EINPUT,
             "design.parametric.groove_depth_mm: value %g: too shallow for sulcus_angle_deg %g "
             "(the facets would vanish): expected at least %.3g mm", p->D, d->sulcus_angle_deg,
             d_min);
    p->gv = rg - p->D;
    p->ax = rg * sa;
    p->av = p->gv - rg * ca;
    p->bx = p->xc - p->Rc * sa;
    p->bv = -p->Rc * (1 - ca);
    p->beta = asin((p->X - p->xc) / p->Rc);
    p->ex = p->X;
    p->ev = -p->Rc + p->Rc * cos(p->beta);
    p->len_groove = rg * p->alpha;
    p->len_facet = facet;
    p->len_condyle = p->Rc * (p->alpha + p->beta);
    p->half_length = p->len_groove + p->len_facet + p->len_condyle;
    return KB_OK;
}

static void uvec(double th, double u[2])
{
    u[0] = -sin(th);
    u[1] = -cos(th);
}

static int init_sagittal(const kb_parametric_design *d, kb__sagittal *s, kb_error *err)
{
    KB_CHECK(err, d->distal_radius_mm > 0 && d->posterior_radius_mm > 0, KB_EINPUT,
             "design.parametric: distal_radius_mm (%g) and posterior_radius_mm (%g) must be "
             "positive", d->distal_radius_mm, d->posterior_radius_mm);
    double ant = d->anterior_arc_deg;
    /* The flange is tangent to the distal arc's anterior end, so its forward
     * tilt from the z axis is 90 - anterior_arc_deg. A non-zero
     * flange_angle_deg therefore sets the anterior arc to 90 - flange_angle. */
    if (d->flange_angle_deg != 0.0)
        ant = 90.0 - d->flange_angle_deg;
    KB_CHECK(err, ant > 0 && ant <= 120, KB_EINPUT,
             "design.parametric.anterior_arc_deg / flange_angle_deg: anterior arc %g deg: "
             "expected in (0, 120]", ant);
    KB_CHECK(err, d->distal_arc_deg > 0 && d->posterior_arc_end_deg > d->distal_arc_deg &&
             d->posterior_arc_end_deg < 180, KB_EINPUT,
             "design.parametric: expected 0 < distal_arc_deg (%g) < posterior_arc_end_deg "
             "(%g) < 180", d->distal_arc_deg, d->posterior_arc_end_deg);
    KB_CHECK(err, d->flange_length_mm >= 0, KB_EINPUT,
             "design.parametric.flange_length_mm: value %g: expected >= 0", d->flange_length_mm);
    s->Rd = d->distal_radius_mm;
    s->Rp = d->posterior_radius_mm;
    s->th_a = ant * KB__DEG;
    s->th_b = d->distal_arc_deg * KB__DEG;
    s->th_e = d->posterior_arc_end_deg * KB__DEG;
    s->C[0] = 0;
    s->C[1] = s->Rd;
    double u[2];
    uvec(s->th_b, u);
    s->Cp[0] = s->C[0] + (s->Rd - s->Rp) * u[0];
    s->Cp[1] = s->C[1] + (s->Rd - s->Rp) * u[1];
    uvec(-s->th_a, u);
    s->P1[0] = s->C[0] + s->Rd * u[0];
    s->P1[1] = s->C[1] + s->Rd * u[1];
    s->up[0] = cos(s->th_a);
    s->up[1] = sin(s->th_a);
    uvec(s->th_e, u);
    s->P3[0] = s->Cp[0] + s->Rp * u[0];
    s->P3[1] = s->Cp[1] + s->Rp * u[1];
    s->len_flange = d->flange_length_mm;
    s->len_distal = s->Rd * (s->th_a + s->th_b);
    s->len_post = s->Rp * (s->th_e - s->th_b);
    s->length = s->len_flange + s->len_distal + s->len_post;
    return KB_OK;
}

int kb__femur_geom_init(const kb_parametric_design *d, kb__femur_geom *g, kb_error *err)
{
    memset(g, 0, sizeof *g);
    KB_CALL(init_profile(d, &g->prof, err));
    KB_CALL(init_sagittal(d, &g->sag, err));
    double hmax = g->prof.D + d->femur_thickness_mm;
    KB_CHECK(err, d->femur_thickness_mm > 0 && hmax < 0.9 * g->sag.Rp, KB_EINPUT,
             "design.parametric.femur_thickness_mm: value %g: expected > 0 and groove depth + "
             "thickness (%g) below 0.9 x posterior_radius_mm (%g)", d->femur_thickness_mm, hmax,
             g->sag.Rp);
    return KB_OK;
}

double kb__profile_h(const kb__profile *p, double x)
{
    x = fabs(x);
    if (x <= p->ax)
        return -(p->gv - sqrt(p->Rg * p->Rg - x * x));
    if (x <= p->bx)
        return -(p->av + (x - p->ax) * tan(p->alpha));
    if (x <= p->ex) {
        double dx = x - p->xc;
        return p->Rc - sqrt(p->Rc * p->Rc - dx * dx);
    }
    return -p->ev + (x - p->ex) * tan(p->beta);
}

void kb__profile_at(const kb__profile *p, double sigma, double *x, double *h)
{
    double sg = sigma < 0 ? -1.0 : 1.0, a = fabs(sigma), px, pv;
    if (a <= p->len_groove) {
        double ph = a / p->Rg;
        px = p->Rg * sin(ph);
        pv = p->gv - p->Rg * cos(ph);
    } else if (a <= p->len_groove + p->len_facet) {
        double t = a - p->len_groove;
        px = p->ax + t * cos(p->alpha);
        pv = p->av + t * sin(p->alpha);
    } else {
        double ph = -p->alpha + (a - p->len_groove - p->len_facet) / p->Rc;
        px = p->xc + p->Rc * sin(ph);
        pv = -p->Rc + p->Rc * cos(ph);
    }
    *x = sg * px;
    *h = -pv;
}

void kb__sagittal_at(const kb__sagittal *s, double arclen, double q[2], double n[2])
{
    double u[2];
    if (arclen <= s->len_flange) {
        double t = s->len_flange - arclen;
        q[0] = s->P1[0] + t * s->up[0];
        q[1] = s->P1[1] + t * s->up[1];
        uvec(-s->th_a, n);
        return;
    }
    arclen -= s->len_flange;
    if (arclen <= s->len_distal) {
        double th = -s->th_a + arclen / s->Rd;
        uvec(th, u);
        q[0] = s->C[0] + s->Rd * u[0];
        q[1] = s->C[1] + s->Rd * u[1];
        n[0] = u[0];
        n[1] = u[1];
        return;
    }
    arclen -= s->len_distal;
    if (arclen <= s->len_post) {
        double th = s->th_b + arclen / s->Rp;
        uvec(th, u);
        q[0] = s->Cp[0] + s->Rp * u[0];
        q[1] = s->Cp[1] + s->Rp * u[1];
        n[0] = u[0];
        n[1] = u[1];
        return;
    }
    double t = arclen - s->len_post;
    q[0] = s->P3[0] - cos(s->th_e) * t;
    q[1] = s->P3[1] + sin(s->th_e) * t;
    uvec(s->th_e, n);
}

/* Closest point on a ray o + t d (t >= 0); returns squared distance. */
static double ray_closest(const double o[2], const double dir[2], const double p[2], double q[2])
{
    double t = (p[0] - o[0]) * dir[0] + (p[1] - o[1]) * dir[1];
    if (t < 0)
        t = 0;
    q[0] = o[0] + t * dir[0];
    q[1] = o[1] + t * dir[1];
    return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]);
}

/* Closest point on an arc c + R (-sin th, -cos th), th in [t0, t1]. */
static double arc_closest(const double c[2], double R, double t0, double t1, const double p[2],
                          double q[2], double n[2])
{
    double th = clampd(atan2(-(p[0] - c[0]), -(p[1] - c[1])), t0, t1);
    uvec(th, n);
    q[0] = c[0] + R * n[0];
    q[1] = c[1] + R * n[1];
    return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]);
}

/* Signed normal offset r of (y, z) from the sagittal curve and the normal. */
static double sagittal_offset(const kb__sagittal *s, const double yz[2], double n_out[2])
{
    double q[2], n[2], best, d;
    best = ray_closest(s->P1, s->up, yz, q);
    uvec(-s->th_a, n_out);
    double r = (yz[0] - q[0]) * n_out[0] + (yz[1] - q[1]) * n_out[1];
    d = arc_closest(s->C, s->Rd, -s->th_a, s->th_b, yz, q, n);
    if (d < best) {
        best = d;
        n_out[0] = n[0];
        n_out[1] = n[1];
        r = (yz[0] - q[0]) * n[0] + (yz[1] - q[1]) * n[1];
    }
    d = arc_closest(s->Cp, s->Rp, s->th_b, s->th_e, yz, q, n);
    if (d < best) {
        best = d;
        n_out[0] = n[0];
        n_out[1] = n[1];
        r = (yz[0] - q[0]) * n[0] + (yz[1] - q[1]) * n[1];
    }
    double tdir[2] = {-cos(s->th_e), sin(s->th_e)};
    d = ray_closest(s->P3, tdir, yz, q);
    if (d < best) {
        uvec(s->th_e, n_out);
        r = (yz[0] - q[0]) * n_out[0] + (yz[1] - q[1]) * n_out[1];
    }
    return r;
}

/* Signed 2-D distance from (x >= 0, v) to the folded coronal profile. */
static double profile_distance(const kb__profile *p, double x, double v, double g[2])
{
    double best, d, dx, dv, q[2], n[2], phi;
    /* groove-bottom arc: centre (0, gv), points (Rg sin ph, gv - Rg cos ph) */
    double ph = clampd(atan2(x, -(v - p->gv)), 0.0, p->alpha);
    q[0] = p->Rg * sin(ph);
    q[1] = p->gv - p->Rg * cos(ph);
    n[0] = -sin(ph);
    n[1] = cos(ph);
    dx = x - q[0];
    dv = v - q[1];
    best = dx * dx + dv * dv;
    phi = dx * n[0] + dv * n[1];
    g[0] = n[0];
    g[1] = n[1];
    /* facet A-B */
    double ca = cos(p->alpha), sa = sin(p->alpha);
    double t = clampd((x - p->ax) * ca + (v - p->av) * sa, 0.0, p->len_facet);
    dx = x - (p->ax + t * ca);
    dv = v - (p->av + t * sa);
    d = dx * dx + dv * dv;
    if (d < best) {
        best = d;
        g[0] = -sa;
        g[1] = ca;
        phi = dx * g[0] + dv * g[1];
    }
    /* condyle arc: centre (xc, -Rc), points (xc + Rc sin ph, -Rc + Rc cos ph) */
    ph = clampd(atan2(x - p->xc, v + p->Rc), -p->alpha, p->beta);
    n[0] = sin(ph);
    n[1] = cos(ph);
    dx = x - (p->xc + p->Rc * n[0]);
    dv = v - (-p->Rc + p->Rc * n[1]);
    d = dx * dx + dv * dv;
    if (d < best) {
        best = d;
        g[0] = n[0];
        g[1] = n[1];
        phi = dx * g[0] + dv * g[1];
    }
    /* outer tangent ray from E */
    double cb = cos(p->beta), sb = sin(p->beta);
    t = (x - p->ex) * cb - (v - p->ev) * sb;
    if (t < 0)
        t = 0;
    dx = x - (p->ex + t * cb);
    dv = v - (p->ev - t * sb);
    d = dx * dx + dv * dv;
    if (d < best) {
        g[0] = sb;
        g[1] = cb;
        phi = dx * g[0] + dv * g[1];
    }
    return phi;
}

double kb__femur_distance(const kb__femur_geom *g, const double p[3], double grad[3])
{
    double n[2], gp[2], yz[2] = {p[1], p[2]};
    double r = sagittal_offset(&g->sag, yz, n);
    double ax = fabs(p[0]);
    double phi = profile_distance(&g->prof, ax, r, gp);
    if (grad) {
        grad[0] = p[0] < 0 ? -gp[0] : gp[0];
        grad[1] = gp[1] * n[0];
        grad[2] = gp[1] * n[1];
    }
    return phi;
}

double kb_parametric_femur_distance(const kb_parametric_design *d, const double p[3], double grad[3])
{
    kb__femur_geom g;
    if (kb__femur_geom_init(d, &g, NULL) != KB_OK) {
        if (grad)
            grad[0] = grad[1] = grad[2] = 0;
        return NAN;
    }
    return kb__femur_distance(&g, p, grad);
}

/* Minimum over th in [t0, t1] of A sin th + B cos th; returns th. */
static double sinusoid_min(double A, double B, double t0, double t1)
{
    double ts = atan2(A, B) + KB__PI; /* global minimum */
    while (ts > t1)
        ts -= 2 * KB__PI;
    while (ts < t0)
        ts += 2 * KB__PI;
    if (ts <= t1)
        return ts;
    double f0 = A * sin(t0) + B * cos(t0), f1 = A * sin(t1) + B * cos(t1);
    return f0 <= f1 ? t0 : t1;
}

static void to_T(const double x_F[3], const double R[9], const double C[3], const double t[3],
                 double out[3])
{
    double d[3] = {x_F[0] - C[0], x_F[1] - C[1], x_F[2] - C[2]};
    for (int i = 0; i < 3; i++)
        out[i] = R[3 * i] * d[0] + R[3 * i + 1] * d[1] + R[3 * i + 2] * d[2] + C[i] - t[i];
}

void kb__crest_lowest(const kb__femur_geom *g, double x_crest, const double R[9],
                      const double t[3], double out_T[3])
{
    const kb__sagittal *s = &g->sag;
    double C3[3] = {0, s->C[0], s->C[1]};
    double cand[4][3], best = INFINITY;
    /* arcs: z_T(th) = const + R_a (-R_zy sin th - R_zz cos th) */
    double A = -R[7], B = -R[8];
    double th = sinusoid_min(A, B, -s->th_a, s->th_b);
    cand[0][0] = x_crest;
    cand[0][1] = s->C[0] - s->Rd * sin(th);
    cand[0][2] = s->C[1] - s->Rd * cos(th);
    th = sinusoid_min(A, B, s->th_b, s->th_e);
    cand[1][0] = x_crest;
    cand[1][1] = s->Cp[0] - s->Rp * sin(th);
    cand[1][2] = s->Cp[1] - s->Rp * cos(th);
    /* the flange is a segment: its ends */
    cand[2][0] = x_crest;
    cand[2][1] = s->P1[0] + s->len_flange * s->up[0];
    cand[2][2] = s->P1[1] + s->len_flange * s->up[1];
    cand[3][0] = x_crest;
    cand[3][1] = s->P3[0];
    cand[3][2] = s->P3[1];
    for (int k = 0; k < 4; k++) {
        double pt[3];
        to_T(cand[k], R, C3, t, pt);
        if (pt[2] < best) {
            best = pt[2];
            memcpy(out_T, pt, sizeof pt);
        }
    }
}

/* kb_geometry_internal.h - shared internals of the geometry module (not a
 * public contract; names carry the kb__ prefix).
 *
 * The parametric femur is described by two planar curves:
 *  - the coronal profile, folded to x >= 0: groove-bottom arc (radius Rg,
 *    concave), straight facet at the half sulcus angle alpha, condyle arc
 *    (radius Rc, crest at x = xc), then a tangent ray beyond the outer edge
 *    x = X (the extension used outside the articular patch);
 *  - the sagittal reference curve in the (y, z) plane: a ray upwards along
 *    the flange, the distal arc (radius Rd about C), the posterior arc
 *    (radius Rp about Cp) and a tangent ray beyond its end.
 * Both are C1 chains, so the closest point is always a perpendicular foot and
 * the signed distance is (p - q) . n at the nearest piece. */
#ifndef KB_GEOMETRY_INTERNAL_H
#define KB_GEOMETRY_INTERNAL_H

#include "kb_geometry.h"

#define KB__PI 3.14159265358979323846
#define KB__DEG (KB__PI / 180.0)

typedef struct kb__profile {
    double D, Rc, Rg, xc, X;    /* groove depth, radii, crest x, outer edge x */
    double alpha, beta;         /* half sulcus angle; outer end angle of the condyle arc */
    double gv;                  /* v of the groove arc centre (0, gv); surface is v = -h */
    double ax, av, bx, bv;      /* facet end points A (groove side) and B (condyle side) */
    double ex, ev;              /* outer end E of the condyle arc */
    double len_groove, len_facet, len_condyle, half_length; /* arc lengths, x >= 0 half */
} kb__profile;

typedef struct kb__sagittal {
    double Rd, Rp;
    double th_a, th_b, th_e;    /* anterior start (-th_a), distal/posterior transition, end (rad) */
    double C[2], Cp[2];         /* (y, z) centres */
    double P1[2], P3[2];        /* distal arc anterior end (flange foot), posterior end */
    double up[2];               /* flange direction (from P1 upwards) */
    double len_flange, len_distal, len_post, length;
} kb__sagittal;

typedef struct kb__femur_geom {
    kb__profile prof;
    kb__sagittal sag;
} kb__femur_geom;

/* Resolves and validates the femoral curves of a design (KB_EINPUT with a
 * message naming the parameter when no valid profile exists). */
int kb__femur_geom_init(const kb_parametric_design *d, kb__femur_geom *g, kb_error *err);

/* Depth h(x) of the coronal profile below the reference curve (extended by
 * the tangent ray beyond |x| = X). */
double kb__profile_h(const kb__profile *p, double x);

/* Point (x, h) of the profile at signed arc length sigma in [-half, half]. */
void kb__profile_at(const kb__profile *p, double sigma, double *x, double *h);

/* Point q and outward unit normal n (y, z) of the sagittal curve at arc
 * length s (0 = flange top, length = posterior end; beyond: rays). */
void kb__sagittal_at(const kb__sagittal *s, double arclen, double q[2], double n[2]);

/* Exact signed distance to the femoral articular sweep, unit gradient. */
double kb__femur_distance(const kb__femur_geom *g, const double p[3], double grad[3]);

/* Lowest z in T of the crest line x = x_crest for x_T = R (x_F - C) + C - t. */
void kb__crest_lowest(const kb__femur_geom *g, double x_crest, const double R[9],
                      const double t[3], double out_T[3]);

/* ---- mesh building ---- */

/* Growable mesh under construction. */
typedef struct kb__mesh_builder {
    kb_mesh m;
    size_t cap_v, cap_t;
} kb__mesh_builder;

int kb__mb_vertex(kb__mesh_builder *b, double x, double y, double z, int32_t *id);
int kb__mb_triangle(kb__mesh_builder *b, int32_t a, int32_t c, int32_t d);
/* Triangulates the strip between polylines A (na ids, params ta) and B (nb,
 * tb), both parameterised 0..1; flip reverses the orientation. */
int kb__mb_zipper(kb__mesh_builder *b, const int32_t *A, const double *ta, size_t na,
                  const int32_t *B, const double *tb, size_t nb, int flip);
/* Shrinks the arrays to size and moves the mesh out. */
void kb__mb_finish(kb__mesh_builder *b, kb_mesh *out);

/* A slab: top grid ni x nj (vertex ids row-major, i slow), the bottom grid on
 * the index subsets is[], js[] (must include 0 and n-1), walls between. The
 * top is oriented so that (e_j x e_i) points out. */
typedef void (*kb__slab_fn)(const void *ctx, int i, int j, double out[3]);
int kb__mb_slab(kb__mesh_builder *b, int ni, int nj, kb__slab_fn top, kb__slab_fn bottom,
                const void *ctx, int step_i, int step_j);

/* Reverses every triangle if the volume is negative. */
void kb__mesh_orient_outward(kb_mesh *m);

/* Releases a contact surface's arrays. */
void kb__contact_surface_free(kb_contact_surface *s);

/* ---- components (parametric) ---- */
int kb__build_femur(const kb_parametric_design *d, const kb__femur_geom *g, kb_mesh *out,
                    size_t *n_articular_vertices, kb_error *err);
int kb__build_insert(const kb_parametric_design *d, const kb__femur_geom *g, kb_mesh *out,
                     kb_contact_surface *cs, kb_error *err);
int kb__build_patella(const kb_parametric_design *d, kb_mesh *out, kb_contact_surface *cs,
                      kb_error *err);
int kb__parametric_landmarks(const kb_study *st, const kb__femur_geom *g,
                             const kb_mesh *patella, kb_landmarks *lm, kb_error *err);

/* Overrides the rules' landmarks by the keys design.landmarks gives
 * (source "given"). phase 0: rotation centre, collateral attachments,
 * tubercle (the tendon halves -+6 mm in x); phase 1: the quadriceps origins
 * (given: -+6 mm; else the Q-angle rule from the proximal poles, which needs
 * patella_origin). */
int kb__landmarks_apply_given(const kb_study *st, kb_landmarks *lm, int phase, kb_error *err);
/* Landmarks of an imported or mixed design (kb_geometry_rules.c): the mesh
 * rules for the mesh components, the parametric values for the others, the
 * given keys over both; needs the components, the contact surfaces and the
 * femoral distance field. Warns (kb_log_warn) or fails (KB_EINPUT) naming
 * the landmark and its value when a rule's result is implausible. */
int kb__mesh_landmarks(const kb_study *st, kb_implant *imp, kb_error *err);
/* Insert triangles of the top envelope (facing up, nothing above them). */
int kb__insert_top_envelope(const kb_mesh *m, unsigned char *top, kb_error *err);
/* Base level z of an imported insert (lowest vertex; articular-only: the
 * parametric minimum thickness below the surface's lowest point). */
double kb__insert_base_z(const kb_study *st, const kb_mesh *m);
/* Base plane y of an imported button (the +y-facing level with the most
 * area), its centre (x, z), half its medio-lateral width (x extent) and
 * half its height (z extent), mm, P frame. */
void kb__patella_base(const kb_mesh *m, double *y_base, double centre[2], double *half_width,
                      double *half_height);
/* The patellar tendon (pt_*) and quadriceps (qt_*) points in P from the
 * button's medio-lateral width (mm), the y of its articular apex (the dome's
 * most posterior point) and its base centre (x, z) (docs/geometry.md,
 * "Patellar poles"): the patella is the button's width plus a 4 mm rim each
 * side, as tall as it is wide, the button centred on it; the points are
 * 15 mm anterior of the apex (the resurfaced patella restores the native
 * thickness, so the tendons keep their depth below the articular surface:
 * 6 mm into the bone behind a 9 mm button), -+6 mm either side of the
 * centre, at the poles. The one rule for parametric (width =
 * patella_diameter_mm, apex at y = -patella_thickness_mm) and imported
 * buttons. */
void kb__patella_poles(double button_width, double y_apex, const double centre[2], kb_landmarks *lm);

/* The trochlear arc of a femur mesh (F frame), the surface the quadriceps
 * tendon wraps over (docs/geometry.md, "Quadriceps wrap and peak PF"): per 1-degree
 * sector about the rotation centre C = (y, z), from distal (0 deg, -z) to
 * anterior (90 deg, +y), the vertex farthest from C (the trochlear crests,
 * over the whole width), and the least-squares circle through them: its
 * centre (y, z) and radius (mm) and the RMS distance of the sector points
 * from it (mm). Returns 0 (outputs unspecified) when fewer than 30 sectors
 * hold a vertex or no circle fits. */
int kb__trochlear_arc(const kb_mesh *m, const double C[2], double centre[2], double *radius,
                      double *rms);

/* Fills a contact surface from the triangles flagged in is_articular (NULL:
 * all); thickness and region from the callback. */
typedef void (*kb__cs_fn)(const void *ctx, const double c[3], double *thickness, int *region);
int kb__contact_surface_from(const kb_mesh *m, const unsigned char *is_articular,
                             kb__cs_fn fn, const void *ctx, kb_contact_surface *cs,
                             kb_error *err);

/* ---- distance field ---- */
typedef double (*kb__sdf_fn)(const void *ctx, const double p[3], double grad[3]);
/* Builds the narrow-band field over the box lo..hi with node spacing h and
 * band half-width band, sampling fn (thread-safe) with `threads` threads. */
int kb__distance_build(kb__sdf_fn fn, const void *ctx, const double lo[3], const double hi[3],
                       double h, double band, int threads, kb_distance_field **out,
                       kb_error *err);
/* kb__distance_build; with skip_far, nodes that are corners of no cell
 * within the band (by the 1-Lipschitz bound from their sampled neighbours)
 * store that lower bound of |phi| and a zero gradient instead of a sample:
 * values within the band are unchanged, values beyond it are lower bounds
 * of the distance (never "farther" than the truth). */
int kb__distance_build_ex(kb__sdf_fn fn, const void *ctx, const double lo[3], const double hi[3],
                          double h, double band, int threads, int skip_far,
                          kb_distance_field **out, kb_error *err);
void kb__distance_destroy(kb_distance_field **f);

/* Prefetches the field nodes a query at p will read (no effect outside the
 * stored bricks): issue it for a batch of points, then evaluate them, so
 * that their cache misses overlap instead of queueing one after another. */
void kb__distance_prefetch(const kb_distance_field *f, const double p[3]);
/* kb_distance_eval that computes hess only where phi < cutoff (elsewhere it
 * is zeroed; grad is always computed when asked for): the contact loop needs
 * second derivatives only for penetrating points. Same return value as
 * kb_distance_eval. */
int kb__distance_eval_below(const kb_distance_field *f, const double p[3], double cutoff,
                            double *phi, double grad[3], double hess[9]);
/* Bytes held by the field. */
size_t kb__distance_bytes(const kb_distance_field *f);
/* Number of active blocks and nodes. */
size_t kb__distance_nodes(const kb_distance_field *f);

/* ---- mesh repair (kb_mesh_repair.c) ---- */
typedef struct kb__mesh_repair_report {
    size_t welded;           /* vertices merged into a neighbour closer than the tolerance */
    size_t degenerate;       /* triangles dropped: a repeated vertex or no area */
    size_t fin_pairs;        /* pairs of coincident opposite triangles (zero-volume fins) dropped */
    size_t duplicates;       /* same-orientation copies of a triangle dropped */
    size_t removed_vertices; /* vertices no triangle uses any more (incl. the welded ones) */
} kb__mesh_repair_report;
/* Welds vertices closer than weld_tol_mm, drops degenerate triangles, fins
 * and duplicate copies, and compacts the arrays; r says what changed. */
int kb__mesh_repair(kb_mesh *m, double weld_tol_mm, kb__mesh_repair_report *r, kb_error *err);

typedef struct kb__edge_census {
    size_t open;             /* directed edges without an opposite twin (boundary) */
    size_t misoriented;      /* directed edges used twice (inconsistent orientation or non-manifold) */
    double first_open[3][3]; /* midpoints of the first (up to) three open edges, mm */
    double open_lo[3], open_hi[3]; /* bounding box of all open-edge midpoints */
} kb__edge_census;
int kb__mesh_edge_census(const kb_mesh *m, kb__edge_census *c, kb_error *err);
/* Splits every triangle into four at its edge midpoints (a closed mesh
 * stays closed and oriented; the surface is unchanged). */
int kb__mesh_subdivide(kb_mesh *m, kb_error *err);

/* ---- triangle-mesh signed distance (imported femur) ---- */
typedef struct kb__mesh_sdf kb__mesh_sdf;
/* Builds the distance structure of m (a bounding-volume hierarchy and the
 * angle-weighted face, edge and vertex pseudonormals). m is borrowed: it
 * must stay alive and unchanged until kb__mesh_sdf_destroy. Fails with
 * KB_EFAIL (out of memory) only; *out is then untouched. Not thread-safe
 * (the tree's sort reaches the mesh through a file-level pointer): build
 * one at a time; the queries below are. */
int kb__mesh_sdf_create(const kb_mesh *m, kb__mesh_sdf **out, kb_error *err);
/* The exact signed distance (mm, the mesh's units) from p to the faceted
 * mesh, positive outside (on the side of the nearest feature's
 * pseudonormal: exact for a closed, consistently oriented mesh; for an open
 * one the side of the facets' normals); grad (may be NULL) its gradient,
 * the unit direction from the nearest point (the face normal on the
 * surface). Returns INFINITY and a zero grad for a mesh without triangles.
 * sdf is a kb__mesh_sdf (void for kb__sdf_fn). Thread-safe: a query only
 * reads sdf; each thread keeps its own last nearest triangle as a first
 * bound (a hint: the result does not depend on it). */
double kb__mesh_sdf_eval(const void *sdf, const double p[3], double grad[3]);
/* The signed distance (mm) from p to the smooth surface through the mesh's
 * vertices, which the imported femur's field samples: at the exact nearest
 * point q of the nearest triangle, with barycentric weights u, the normal
 * ns = sum u_k n_k (normalized) and the point P = q - 1/2 sum u_k ((q - v_k)
 * . n_k) n_k (Phong tessellation, shape factor 1/2: exact to fourth order in
 * the angle between neighbouring normals on a sphere); the distance is
 * (p - P) . ns and grad is ns. n_k is the vertex's angle-weighted normal
 * where no two of the vertex's triangles are 30 deg or more apart; at any
 * other vertex (a crease: a sharp CAD edge or corner) it is the
 * angle-weighted normal of the vertex's triangles within 30 deg of this
 * triangle (its side of the crease), and the smooth distance is blended
 * out towards such vertices (weight sum u_k [vertex k smooth]: the exact
 * distance on an edge between two crease vertices), so on a flat face next
 * to a crease it is the exact distance. Value and grad are continuous
 * across facet edges away from creases (they only depend on the edge's two
 * vertices there). Where the exact gradient ge and ns disagree (cos <=
 * 0.8, 36.9 deg: outside convex edges, where ns points against ge or the
 * normals nearly cancel) the result is the exact distance and its
 * gradient; between cos 0.8 and 0.95 (18.2 deg) a smoothstep blends the
 * two (value and grad blended with the same weight; grad is then not the
 * value's exact derivative). Same failure (INFINITY, zero grad) and
 * thread-safety as kb__mesh_sdf_eval. */
double kb__mesh_sdf_eval_smooth(const void *sdf, const double p[3], double grad[3]);
/* Frees s and sets *s to NULL; accepts NULL and *s == NULL. */
void kb__mesh_sdf_destroy(kb__mesh_sdf **s);

#endif

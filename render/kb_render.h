/* kb_render.h - off-screen images and videos of one run's state.
 *
 * render/ reads a run directory's state.h5 through kb_state.h and nothing
 * else (it never calls the solver), draws it with OSMesa (software OpenGL
 * 4.5 core profile, llvmpipe, no X display) into a multisampled framebuffer,
 * reads the pixels back, adds anti-aliased overlays through the OpenCV shim
 * (kb_cv.h) and writes H.264 videos and PNG key frames.
 *
 * Views (one video each), everything in the frames of docs/state.md:
 *   insert    the insert's articular surface from above (tibia frame T,
 *             orthographic, anterior up, lateral right), coloured by contact
 *             pressure (viridis, one fixed scale per run), colour bar in MPa,
 *             medial and lateral centre-of-pressure paths so far;
 *   patella   the button's articular surface seen from the femur (patella
 *             frame P, orthographic, proximal up), coloured by pressure, with
 *             the patellofemoral centre-of-pressure path;
 *   tracking  the femoral component and the moving patella in the femur
 *             frame F: anterior view (left) and skyline view along the
 *             femoral axis (right), with the patella's path so far;
 *   overview  an oblique perspective view of femoral component, insert,
 *             patella and tibial tray (the state's tray mesh, else a
 *             parametric one) in T with the patellar tendon, quadriceps
 *             tendon, MCL and LCL as tubes coloured by force (plasma, N);
 *             its camera follows the knee: one per step, framed on the
 *             implant at that step and smoothed over the steps;
 *   vonmises  deformable runs only (kb_run_info.insert_volume): the insert
 *             view's camera and overlays, the faces coloured by the largest
 *             von Mises stress under them (plasma, 0 .. the run's peak von
 *             Mises), colour bar in MPa with the PE yield stress marked
 *             (materials.pe_yield_stress_MPa of the run's study, 25 MPa if
 *             absent), the step's peak von Mises and equivalent plastic strain.
 * A model without patella (with_patella = 0) has no patella and tracking
 * views; a rigid run has no vonmises view. Every frame carries the cycle, step, cycle %, flexion angle and key
 * forces, a SYNTHETIC LOADS mark when the run's loads are synthetic, and an
 * INCOMPLETE mark (steps available of planned) for an incomplete run.
 *
 * Output (kb_render_run), built in a temporary sibling and renamed into
 * place only when complete (an earlier render/ is replaced only then):
 *   <run>/render/<view>.mp4                 H.264 (.webm VP8 as fallback)
 *   <run>/render/keyframe_<view>_<tag>.png   tag: peak_pf, peak_tf,
 *                                            max_flexion, step<NNNN> (--every)
 *   <run>/render/manifest.csv               kind,view,tag,step,flexion_deg,path
 *                                            (path relative to the run dir)
 *
 * Lifecycle: kb_renderer_create / _draw / _project / kb_renderer_destroy(&r)
 * for single frames (tests, tools); kb_render_run for a whole directory.
 * Not thread-safe: one renderer per thread (it owns an OSMesa context that is
 * current in the creating thread).
 */
#ifndef KB_RENDER_H
#define KB_RENDER_H

#include <stddef.h>

#include "kb_cv.h"
#include "kb_error.h"

typedef enum kb_render_view {
    KB_VIEW_INSERT = 0,
    KB_VIEW_PATELLA = 1,
    KB_VIEW_TRACKING = 2,
    KB_VIEW_OVERVIEW = 3,
    KB_VIEW_VONMISES = 4,
    KB_VIEW_COUNT = 5
} kb_render_view;

/* Bit of a view in kb_render_desc.views. */
#define KB_VIEW_BIT(v) (1u << (v))
#define KB_VIEW_ALL ((1u << KB_VIEW_COUNT) - 1u)

/* Name of a view ("insert", "patella", "tracking", "overview", "vonmises"),
 * "" if out of range. */
const char *kb_render_view_name(int view);

/* Parses a comma-separated list of view names (e.g. "insert,patella,overview")
 * into a mask of KB_VIEW_BIT. "all" anywhere in the list gives 0, which
 * kb_render_desc.views reads as "every view the run has" (so "all" on a
 * rigid run leaves out vonmises instead of failing). An unknown name is
 * KB_EINPUT naming it and the valid names. */
int kb_render_parse_views(const char *list, unsigned *mask, kb_error *err);

/* The pressure colormap (viridis, 256 entries as in matplotlib): t in [0, 1]
 * (clamped) to the RGB of entry round(255 t). */
kb_rgb kb_render_colormap(double t);

/* The force colormap of the tendon and ligament tubes (plasma). */
kb_rgb kb_render_force_colormap(double t);

/* The von Mises colormap of the vonmises view: plasma as well (a different
 * map from the pressure's viridis, so the two insert views are not
 * confused; forces and stresses never share a view). */
kb_rgb kb_render_stress_colormap(double t);

/* Checks the environment before an OSMesa context is created: GALLIUM_DRIVER
 * must be unset, "llvmpipe" or "softpipe" (other drivers such as zink crash
 * inside context creation without a message). KB_EINPUT with the value and
 * the fix otherwise. */
int kb_render_check_environment(kb_error *err);

/* Options; the zero value means the defaults. */
typedef struct kb_render_desc {
    int width, height;          /* frame size in pixels, even; 0 = 1280 x 720 */
    double fps;                 /* video frame rate; 0 = 30 */
    unsigned views;             /* KB_VIEW_BIT mask; 0 = every view the run has
                                   (vonmises only for a deformable run) */
    int every;                  /* also a key frame every N steps (0 = none) */
    int stride;                 /* one video frame every stride steps; 0 = 1 (every step) */
    double pressure_scale_MPa;  /* top of the colour bars; 0 = the run's peak pressure on each
                                   surface (insert and button get their own scale) */
    double patella_scale_MPa;   /* > 0: top of the button's bar alone (overrides the above) */
    double force_scale_N;       /* > 0: top of the tube force bar (0 = the run's largest force) */
    double von_mises_scale_MPa; /* > 0: top of the vonmises bar (0 = the run's peak) */
    const char *font_path;      /* NULL = KB_CV_DEFAULT_FONT */
    int samples;                /* MSAA samples: 0 = 4, 1 = none; at most 8 */
    int no_video;               /* 1: key frames and manifest only */
    int quiet_progress;         /* 1: no progress bar */
} kb_render_desc;

/* What kb_render_run did. */
typedef struct kb_render_summary {
    int steps_planned;          /* rows the run planned (n_steps + 1) */
    int steps_available;        /* rows present in the state file */
    int complete;               /* the state's complete attribute */
    unsigned views;             /* views rendered (KB_VIEW_BIT mask) */
    int n_videos, n_keyframes;
    int frames_per_view;        /* video frames of each video */
    int stride;                 /* video frame every stride steps (resolved) */
    double pressure_scale_MPa;  /* colour bar top used for the insert */
    double patella_scale_MPa;   /* and for the patellar button */
    double force_scale_N;       /* tube colour top used */
    double von_mises_scale_MPa; /* vonmises colour bar top (the run's peak; 0 = rigid run) */
    double yield_stress_MPa;    /* the yield mark of that bar (0 = rigid run) */
    double seconds;             /* wall time of rendering + encoding */
    double frames_per_second;   /* all views' frames / seconds */
    char codec[8];              /* "h264" or "vp8" ("" without videos) */
    char dir[4096];             /* the render directory written */
} kb_render_summary;

typedef struct kb_renderer kb_renderer;

/* Opens run_dir's state (a directory holding state.h5, or the .h5 path),
 * reads every available step, checks the environment and font, creates the
 * OSMesa context and uploads the display meshes. A missing or corrupt state
 * or a missing font is KB_EINPUT naming the file; a state with no step is
 * KB_EINPUT. Views the run does not have (patella views of a no-patella
 * model) are dropped from desc->views silently; asking only for those is
 * KB_EINPUT. Asking for vonmises on a rigid run is KB_EINPUT naming the view
 * and saying the run is rigid. */
int kb_renderer_create(const char *run_dir, const kb_render_desc *desc, kb_renderer **out,
                       kb_error *err);

/* Steps available (rows), the views that will be drawn (mask) and the colour
 * scales in use. */
int kb_renderer_steps(const kb_renderer *r);
unsigned kb_renderer_views(const kb_renderer *r);
double kb_renderer_pressure_scale(const kb_renderer *r);
/* Top of the vonmises colour bar (MPa; 0 for a rigid run) and the PE yield
 * stress marked on it (MPa; 0 for a rigid run). */
double kb_renderer_von_mises_scale(const kb_renderer *r);
double kb_renderer_yield_stress(const kb_renderer *r);

/* Draws view at step (0 .. steps-1) into frame (which must have the
 * renderer's size): the 3D image and all overlays. */
int kb_renderer_draw(kb_renderer *r, int view, int step, kb_cv_image *frame, kb_error *err);

/* Projects a point given in a body's frame (KB_BODY_FEMUR, _INSERT,
 * _PATELLA of kb_state.h; mm) at step into pixel coordinates of view's
 * panel (0; the tracking view has panel 0 anterior, 1 skyline), with the
 * camera of that step (the overview's moves; the others are fixed). Returns
 * KB_OK, or KB_EINPUT for a view, panel, body or step out of range. */
int kb_renderer_project(const kb_renderer *r, int view, int panel, int body, int step,
                        const double xyz[3], double *px, double *py, kb_error *err);

void kb_renderer_destroy(kb_renderer **r);

/* Renders every requested view of the run in run_dir into <run_dir>/render/
 * (layout above): video frames at every stride-th available step, the key
 * frames, the manifest. The steps rendered are those present (an
 * incomplete run renders what exists and says so in the log and on every
 * frame). Rendering and encoding overlap (one encoder thread per view).
 * On failure nothing new is left behind (the temporary directory is removed,
 * an earlier render/ stays). sum may be NULL. */
int kb_render_run(const char *run_dir, const kb_render_desc *desc, kb_render_summary *sum,
                  kb_error *err);

/* Renders two runs side by side into out_dir (an atomic directory: an
 * existing one is replaced only with force): per view both runs have
 * (desc->views, 0 = all of them), compare_<view>.mp4 and the key frames
 * compare_<view>_peak_tf.png / _peak_pf.png (run A's steps), and
 * manifest.csv (paths relative to out_dir). A frame of desc's size (both
 * multiples of 4; default 1280 x 720) holds four quarters: run A's frame
 * (top left) and run B's at the same fraction of its cycle (top right),
 * each rendered on the SAME colour scales (the larger of the two runs'
 * peaks per surface, or desc->pressure_scale_MPa) and badged "A" / "B"
 * with its study, cycle and contact mode; bottom left the smooth
 * difference A - B (blue - white - red, symmetric, the cycle's largest
 * |A - B|) when the view's surface is the same mesh in both runs, else
 * both runs' peak pressures over the cycle; bottom right both runs'
 * tibiofemoral and patellofemoral forces over the cycle with a cursor at
 * the frame. Missing or corrupt states are KB_EINPUT naming the file; a
 * view not in both runs is KB_EINPUT. sum (may be NULL): views, scales,
 * frames per video, videos, key frames, seconds, dir. */
int kb_render_compare(const char *run_a, const char *run_b, const kb_render_desc *desc, const char *out_dir,
                      int force, kb_render_summary *sum, kb_error *err);

/* A montage of n runs' insert view, each at its own step of peak
 * tibiofemoral force, on ONE pressure colour scale (pressure_scale_MPa,
 * or 0: the largest insert pressure of all the runs), into png_path: tiles
 * of 320 x 180 pixels (drawn at 640 x 360 and shrunk), at most 5 a row,
 * each under its label (labels[i], NULL = the run directory) with the step
 * and F_tf. Each tile's colour bar shows the shared scale. A missing or
 * corrupt state is KB_EINPUT naming it. info (may be NULL): what was drawn. */
typedef struct kb_render_montage_info {
    int n, width, height;   /* tiles, picture size (pixels) */
    double scale_MPa;       /* the shared colour scale */
    int first_step;         /* the first run's peak TF step */
} kb_render_montage_info;
int kb_render_montage(const char *const *run_dirs, const char *const *labels, int n,
                      double pressure_scale_MPa, const char *png_path, kb_render_montage_info *info,
                      kb_error *err);
/* kb_render_montage on the runs' own shared peak, the signature of the
 * study report's kb_report_desc.montage. */
int kb_render_study_montage(const char *const *run_dirs, const char *const *labels, int n, const char *png_path,
                            kb_error *err);

#endif

/* kb_cv.h - the project's only C++: a thin C shim around exactly the parts of
 * OpenCV that render/ and report/ use (images, anti-aliased drawing,
 * FreeType text, PNG files, H.264/VP8 video through the FFmpeg backend).
 *
 * Contract for every function below: it never throws and never exits; every
 * cv::Exception (and std::exception) is caught at this boundary and returned
 * as a status (KB_EFAIL, or KB_EINPUT for a bad path/font/size) with a
 * message in err; the void drawing calls keep it on the image instead
 * (kb_cv_image_check). Handles are opaque with one lifecycle:
 * kb_cv_*_create/_open ... kb_cv_*_destroy/_close(&h) (NULL-safe, sets NULL).
 *
 * Images are 8-bit, 3 channels, stored BGR internally; every colour in this
 * API is given as RGB (kb_rgb). Coordinates are pixels, x right, y down, as
 * doubles (sub-pixel positions are honoured by anti-aliased drawing through
 * OpenCV's shift bits).
 *
 * Implementation split (one module, two files): kb_cv.cpp holds images,
 * text, PNG and video; kb_cv_draw.cpp holds the drawing primitives.
 */
#ifndef KB_CV_H
#define KB_CV_H

#include <stddef.h>
#include <stdint.h>

#include "kb_error.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct kb_rgb {
    uint8_t r, g, b;
} kb_rgb;

/* ------------------------------------------------------------ images */
typedef struct kb_cv_image kb_cv_image;

/* Creates a width x height image filled with background. Fails with
 * KB_EINPUT for non-positive sizes or sizes above 16384. */
int kb_cv_image_create(int width, int height, kb_rgb background, kb_cv_image **out, kb_error *err);

/* Copies tightly packed RGBA pixels (width*height*4 bytes) into img (same
 * size), flipping rows when bottom_up is 1 (OpenGL read-back order). */
int kb_cv_image_set_rgba(kb_cv_image *img, const uint8_t *rgba, int bottom_up, kb_error *err);

/* Pixel access: a pointer to row y (BGR triplets) and the image size. The
 * pointer stays valid until the image is destroyed. */
uint8_t *kb_cv_image_row(kb_cv_image *img, int y);
int kb_cv_image_width(const kb_cv_image *img);
int kb_cv_image_height(const kb_cv_image *img);

/* Reads the RGB colour of pixel (x, y) (clamped to the image). */
kb_rgb kb_cv_image_pixel(const kb_cv_image *img, int x, int y);

/* The first failure of a drawing call on img (the void functions below:
 * clear, blit, line, polyline, polygon, rectangle, circle keep OpenCV's
 * exception on the image instead of returning it): KB_EFAIL naming the
 * operation and OpenCV's message, KB_OK when none failed. Writing an image
 * with such a failure (kb_cv_image_write_png, kb_cv_video_write) is refused
 * with the same message, so a frame with a missing overlay is never saved
 * as if complete. */
int kb_cv_image_check(const kb_cv_image *img, kb_error *err);

/* Fills the whole image with colour. */
void kb_cv_image_clear(kb_cv_image *img, kb_rgb colour);

/* Resizes src into dst (any sizes) with area averaging (downsampling a 2x
 * drawing for sharp anti-aliased plots). */
int kb_cv_image_resize(const kb_cv_image *src, kb_cv_image *dst, kb_error *err);

/* Copies src into dst with its top-left corner at (x, y), clipped. */
void kb_cv_image_blit(const kb_cv_image *src, kb_cv_image *dst, int x, int y);

/* Writes img as PNG (compression 3) to path, atomically (a temporary file
 * renamed into place). */
int kb_cv_image_write_png(const kb_cv_image *img, const char *path, kb_error *err);

/* Reads a PNG/JPEG into a new image. KB_EINPUT if missing or unreadable. */
int kb_cv_image_read(const char *path, kb_cv_image **out, kb_error *err);

void kb_cv_image_destroy(kb_cv_image **img);

/* ------------------------------------------------------------ text */
typedef struct kb_cv_font kb_cv_font;

/* The default font file (DejaVu Sans from fonts-dejavu-core). */
#define KB_CV_DEFAULT_FONT "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"

/* Loads a TrueType font (NULL = KB_CV_DEFAULT_FONT). A missing or unreadable
 * font is KB_EINPUT with the path in the message. */
int kb_cv_font_open(const char *path, kb_cv_font **out, kb_error *err);
void kb_cv_font_destroy(kb_cv_font **font);

/* Text anchors: where (x, y) sits on the text's box. */
typedef enum kb_cv_anchor {
    KB_CV_LEFT_BASELINE = 0, /* default: x at the left edge, y at the baseline */
    KB_CV_LEFT_TOP, KB_CV_CENTER_TOP, KB_CV_RIGHT_TOP,
    KB_CV_LEFT_MIDDLE, KB_CV_CENTER_MIDDLE, KB_CV_RIGHT_MIDDLE,
    KB_CV_CENTER_BASELINE, KB_CV_RIGHT_BASELINE
} kb_cv_anchor;

/* Draws UTF-8 text, anti-aliased, height_px the font height in pixels.
 * rotate_90 = 1 draws it turned 90 degrees counter-clockwise (y-axis
 * labels), anchored the same way on the rotated box: LEFT/CENTER/RIGHT
 * refer to that box's x extent, TOP/MIDDLE to its y extent, and the
 * BASELINE anchors to its bottom edge (where the text starts). */
int kb_cv_text(kb_cv_image *img, kb_cv_font *font, const char *utf8, double x, double y,
               int height_px, kb_rgb colour, kb_cv_anchor anchor, int rotate_90, kb_error *err);

/* Size of the text's box in pixels (width, height above baseline,
 * depth below baseline). */
int kb_cv_text_size(kb_cv_font *font, const char *utf8, int height_px, int *width, int *ascent,
                    int *descent, kb_error *err);

/* ------------------------------------------------------------ drawing (kb_cv_draw.cpp) */
/* All anti-aliased (LINE_AA), thickness in pixels (may be fractional: it is
 * rounded, minimum 1; more than 32767 fails). Points are xy pairs. A failure
 * is kept on the image (kb_cv_image_check). */
void kb_cv_line(kb_cv_image *img, double x0, double y0, double x1, double y1, kb_rgb colour,
                double thickness);
/* Open polyline through n points (n >= 2); dashed with dash_px > 0
 * (dash and gap of that length). */
void kb_cv_polyline(kb_cv_image *img, const double *xy, size_t n, kb_rgb colour, double thickness,
                    double dash_px);
/* Filled polygon (n >= 3), alpha in [0, 1] blends it over the image. */
void kb_cv_polygon_fill(kb_cv_image *img, const double *xy, size_t n, kb_rgb colour, double alpha);
/* Axis-aligned rectangle, filled (thickness <= 0: the whole pixels of
 * [x0, x1) x [y0, y1), so that adjacent rectangles tile) or outlined. */
void kb_cv_rect(kb_cv_image *img, double x0, double y0, double x1, double y1, kb_rgb colour,
                double thickness);
/* Circle, filled (thickness <= 0) or outlined. */
void kb_cv_circle(kb_cv_image *img, double cx, double cy, double radius, kb_rgb colour,
                  double thickness);

/* ------------------------------------------------------------ video */
typedef struct kb_cv_video kb_cv_video;

typedef struct kb_cv_video_desc {
    int width, height;   /* pixels; 0 = 1280 x 720 */
    double fps;          /* 0 = 30 */
    int allow_vp8;       /* 1: fall back to VP8 .webm when H.264 .mp4 cannot be opened */
} kb_cv_video_desc;

/* Opens a video for writing. path_stem is the file name without extension;
 * the writer tries H.264 ("avc1", .mp4, cv::CAP_FFMPEG) and, if allowed,
 * VP8 ("VP80", .webm). Frames go to a hidden temporary file in the same
 * directory (with the right extension, since OpenCV picks the container from
 * it) that is renamed to the final name only by a successful
 * kb_cv_video_close, so an aborted run leaves no file that looks complete. */
int kb_cv_video_open(const char *path_stem, const kb_cv_video_desc *desc, kb_cv_video **out,
                     kb_error *err);

/* The final path (stem + ".mp4" or ".webm") the video will have. */
const char *kb_cv_video_path(const kb_cv_video *v);
/* The codec chosen: "h264" or "vp8". */
const char *kb_cv_video_codec(const kb_cv_video *v);

/* Appends one frame (same size as the video). */
int kb_cv_video_write(kb_cv_video *v, const kb_cv_image *frame, kb_error *err);

/* Finishes the file and renames it into place; destroys the handle. */
int kb_cv_video_close(kb_cv_video **v, kb_error *err);

/* Abandons the video: deletes the temporary file; destroys the handle. NULL-safe. */
void kb_cv_video_abort(kb_cv_video **v);

#ifdef __cplusplus
}
#endif

#endif

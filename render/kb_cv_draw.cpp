// kb_cv_draw.cpp - anti-aliased drawing primitives of the OpenCV shim; see
// kb_cv.h. Sub-pixel coordinates go through OpenCV's shift bits. The
// functions return void; an OpenCV failure (a bad thickness, an exception
// thrown inside) is kept on the image (kb__cv_image_fail) and reported by
// kb_cv_image_check and by writing the image.
extern "C" {
#include "kb_error.h"
}
#include "kb_cv.h"
#include "kb_cv_internal.hpp"

#include <math.h>

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>


enum { SHIFT = 4 };
static const double SCALE = 16.0; /* 1 << SHIFT */

static cv::Scalar bgr(kb_rgb c) { return cv::Scalar(c.b, c.g, c.r); }
static cv::Point fix(double x, double y) { return cv::Point((int)lround(x * SCALE), (int)lround(y * SCALE)); }
static int thick(double t)
{
    int i = (int)lround(t);
    return i < 1 ? 1 : i;
}

extern "C" void kb_cv_line(kb_cv_image *img, double x0, double y0, double x1, double y1,
                           kb_rgb colour, double thickness)
{
    try {
        cv::line(img->mat, fix(x0, y0), fix(x1, y1), bgr(colour), thick(thickness), cv::LINE_AA, SHIFT);
    }
    KB__CV_CATCH_ON_IMAGE(img, "line")
}

extern "C" void kb_cv_polyline(kb_cv_image *img, const double *xy, size_t n, kb_rgb colour,
                               double thickness, double dash_px)
{
    if (!xy || n < 2)
        return;
    try {
        int t = thick(thickness);
        if (dash_px <= 0) {
            std::vector<cv::Point> pts(n);
            for (size_t i = 0; i < n; i++)
                pts[i] = fix(xy[2 * i], xy[2 * i + 1]);
            const cv::Point *p = pts.data();
            int np = (int)n;
            cv::polylines(img->mat, &p, &np, 1, false, bgr(colour), t, cv::LINE_AA, SHIFT);
            return;
        }
        /* Dashes of dash_px on, dash_px off, continued across vertices. */
        double phase = 0; /* distance travelled in the current on/off period */
        int on = 1;
        for (size_t i = 0; i + 1 < n; i++) {
            double ax = xy[2 * i], ay = xy[2 * i + 1], bx = xy[2 * i + 2], by = xy[2 * i + 3];
            double len = hypot(bx - ax, by - ay), s = 0;
            while (s < len) {
                double step = fmin(dash_px - phase, len - s);
                if (on) {
                    double u0 = s / len, u1 = (s + step) / len;
                    cv::line(img->mat, fix(ax + u0 * (bx - ax), ay + u0 * (by - ay)),
                             fix(ax + u1 * (bx - ax), ay + u1 * (by - ay)), bgr(colour), t,
                             cv::LINE_AA, SHIFT);
                }
                s += step;
                phase += step;
                if (phase >= dash_px - 1e-9) {
                    phase = 0;
                    on = !on;
                }
            }
        }
    }
    KB__CV_CATCH_ON_IMAGE(img, "polyline")
}

extern "C" void kb_cv_polygon_fill(kb_cv_image *img, const double *xy, size_t n, kb_rgb colour,
                                   double alpha)
{
    if (!xy || n < 3 || alpha <= 0)
        return;
    try {
        if (alpha >= 1) {
            std::vector<cv::Point> pts(n);
            for (size_t i = 0; i < n; i++)
                pts[i] = fix(xy[2 * i], xy[2 * i + 1]);
            const cv::Point *p = pts.data();
            int np = (int)n;
            cv::fillPoly(img->mat, &p, &np, 1, bgr(colour), cv::LINE_AA, SHIFT);
            return;
        }
        double minx = xy[0], maxx = xy[0], miny = xy[1], maxy = xy[1];
        for (size_t i = 1; i < n; i++) {
            minx = fmin(minx, xy[2 * i]);
            maxx = fmax(maxx, xy[2 * i]);
            miny = fmin(miny, xy[2 * i + 1]);
            maxy = fmax(maxy, xy[2 * i + 1]);
        }
        cv::Rect box((int)floor(minx) - 1, (int)floor(miny) - 1, (int)(ceil(maxx) - floor(minx)) + 3,
                     (int)(ceil(maxy) - floor(miny)) + 3);
        box &= cv::Rect(0, 0, img->mat.cols, img->mat.rows);
        if (box.empty())
            return;
        cv::Mat roi = img->mat(box);
        cv::Mat overlay = roi.clone();
        std::vector<cv::Point> pts(n);
        for (size_t i = 0; i < n; i++)
            pts[i] = fix(xy[2 * i] - box.x, xy[2 * i + 1] - box.y);
        const cv::Point *p = pts.data();
        int np = (int)n;
        cv::fillPoly(overlay, &p, &np, 1, bgr(colour), cv::LINE_AA, SHIFT);
        cv::addWeighted(overlay, alpha, roi, 1.0 - alpha, 0.0, roi);
    }
    KB__CV_CATCH_ON_IMAGE(img, "polygon fill")
}

extern "C" void kb_cv_rect(kb_cv_image *img, double x0, double y0, double x1, double y1,
                           kb_rgb colour, double thickness)
{
    try {
        if (thickness <= 0) {
            /* filled: whole pixels, so that adjacent rectangles tile exactly */
            cv::Rect r((int)lround(fmin(x0, x1)), (int)lround(fmin(y0, y1)), 0, 0);
            r.width = (int)lround(fmax(x0, x1)) - r.x;
            r.height = (int)lround(fmax(y0, y1)) - r.y;
            r &= cv::Rect(0, 0, img->mat.cols, img->mat.rows);
            if (!r.empty())
                img->mat(r).setTo(bgr(colour));
            return;
        }
        cv::rectangle(img->mat, fix(x0, y0), fix(x1, y1), bgr(colour), thick(thickness), cv::LINE_AA,
                      SHIFT);
    }
    KB__CV_CATCH_ON_IMAGE(img, "rectangle")
}

extern "C" void kb_cv_circle(kb_cv_image *img, double cx, double cy, double radius, kb_rgb colour,
                             double thickness)
{
    if (radius <= 0)
        return;
    try {
        cv::circle(img->mat, fix(cx, cy), (int)lround(radius * SCALE), bgr(colour),
                   thickness <= 0 ? cv::FILLED : thick(thickness), cv::LINE_AA, SHIFT);
    }
    KB__CV_CATCH_ON_IMAGE(img, "circle")
}

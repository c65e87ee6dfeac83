// kb_cv_internal.hpp - the image handle shared by the two files of the
// OpenCV shim (kb_cv.cpp, kb_cv_draw.cpp). Private to render/kb_cv*.
#ifndef KB_CV_INTERNAL_HPP
#define KB_CV_INTERNAL_HPP

#include <opencv2/core.hpp>

struct kb_cv_image {
    cv::Mat mat; // CV_8UC3, BGR
    // The first failure of a void drawing call on this image ("" = none):
    // the operation and OpenCV's message. kb_cv_image_check returns it, and
    // writing the image (PNG, video frame) refuses while it is set.
    char error[512] = "";
};

// Records a drawing failure on img (keeps the first one). Never throws.
void kb__cv_image_fail(kb_cv_image *img, const char *op, const char *what) noexcept;

// The catch clauses of a void drawing call: the failure is kept on img.
#define KB__CV_CATCH_ON_IMAGE(img_, op_)                                                     \
    catch (const cv::Exception &e) {                                                         \
        kb__cv_image_fail((img_), (op_), e.what());                                          \
    }                                                                                        \
    catch (const std::bad_alloc &) {                                                         \
        kb__cv_image_fail((img_), (op_), "out of memory");                                   \
    }                                                                                        \
    catch (const std::exception &e) {                                                        \
        kb__cv_image_fail((img_), (op_), e.what());                                          \
    }

#endif

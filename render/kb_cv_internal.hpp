// kb_cv_internal.hpp - the image handle shared by the two files of the
// OpenCV shim (kb_cv.cpp, kb_cv_draw.cpp). Private to render/kb_cv*.
#ifndef KB_CV_INTERNAL_HPP
#define KB_CV_INTERNAL_HPP

#include <opencv2/core.hpp>

struct kb_cv_image {
    cv::Mat mat; // CV_8UC3, BGR
};

#endif

#pragma once
// A PNG writer for the program's plots (8-bit grey, BGR or BGRA images), on zlib alone: writing a plot
// then does not load OpenCV's image codecs (see image_io.hpp), which cost more than the plot itself.
#include <opencv2/core.hpp>
#include <string>

namespace cor {

// The PNG file's bytes: each row filtered by "Up" (plots are mostly flat colour, which it turns into
// zeros), deflated at zlib's default level.
std::string encode_png(const cv::Mat& image);

}  // namespace cor

#pragma once
// A direct reader for the BMP frames high-speed cameras export (uncompressed, 8-bit grey palette):
// one read() and a row copy, several times faster than a general decoder. Anything else is left to
// OpenCV.
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>

namespace cor::tracker {

// The frame, or nothing when the file is not an uncompressed 8-bit grey BMP (then decode it otherwise).
// Throws cor::Error naming the file when it is such a BMP but truncated.
std::optional<cv::Mat> read_grey_bmp(const std::filesystem::path& path);

}  // namespace cor::tracker

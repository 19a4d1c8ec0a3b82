#pragma once
// Lens distortion removed from measured positions (internal to the tracker). Only the centroids are
// corrected, not the frames: a few points per frame instead of a remap of every pixel.
#include <vector>

#include "cor/tracker/detect.hpp"
#include "cor/tracker/track.hpp"

namespace cor::tracker {

// The camera matrix and distortion coefficients of `lens` (k1 alone: focal length = image width,
// principal point at the image centre; or an OpenCV calibration file), for an image of `size`.
// Moves every found detection's centroid to where an ideal pinhole camera would have seen it.
void undistort_detections(const LensOptions& lens, cv::Size size, std::vector<Detection>& detections);

}  // namespace cor::tracker

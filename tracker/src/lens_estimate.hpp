#pragma once
// Radial lens distortion estimated from the free flights (internal to the tracker). A particle in free
// flight moves on a parabola in an ideal camera; a lens's radial distortion bends it by an amount that
// grows with the distance from the image centre, which no parabola follows. When the distortion is not
// given, the k1 (OpenCV's model, r normalised by a focal length equal to the image width, as
// LensOptions::k1) that makes the flights most ballistic is found, and applied when it fits them
// significantly better.
#include <opencv2/core.hpp>
#include <vector>

#include "cor/tracker/bounces.hpp"
#include "cor/tracker/detect.hpp"

namespace cor::tracker {

struct DistortionEstimate {
  bool significant = false;  // the flights fit better by far more than the noise explains
  double k1 = 0, k1_std = 0;
  double rms_before_px = 0, rms_after_px = 0;  // the flights' residuals with k1 = 0 and with k1
  double f_statistic = 0;                      // (RSS(0) - RSS(k1)) / sigma^2: one parameter's gain
  size_t points = 0;
};

// `detections` as measured (distorted); each candidate k1 is applied to a copy and the trajectory
// analysed with `options`.
DistortionEstimate estimate_radial_distortion(const std::vector<Detection>& detections, cv::Size image,
                                              const AnalysisOptions& options);

}  // namespace cor::tracker

#pragma once
// A reference that holds the particle (internal to the tracker). The median of frames spread over the
// recording holds the particle where it is in more than half of them: at rest (reference.cpp finds that
// case), but also where a large particle bounces low for most of the recording. Its image is then cut
// wherever it overlaps that ghost. After a first tracking, the track says where the particle is in each
// sampled frame, and the reference is rebuilt, pixel by pixel, from the sampled frames in which it is
// elsewhere.
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cor/tracker/detect.hpp"
#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

struct GhostFreeReference {
  cv::Mat image;            // of the reference's size and type
  double coverage = 0;      // the largest fraction of the sampled frames that the particle covers a pixel in
  size_t changed_px = 0;    // pixels that differ from the reference by more than the detection threshold
};

// `detections` one per frame of `source` (as tracked against `reference`); `samples` frames spread over
// the recording are read again. Nothing when no pixel is covered in 40% of them, or the rebuilt pixels
// differ from the reference by more than `threshold_grey` (grey levels) over less than a quarter of the
// particle's area (no ghost to remove).
std::optional<GhostFreeReference> reference_without_ghost(const FrameSource& source, const cv::Mat& reference,
                                                          const std::vector<Detection>& detections, int samples,
                                                          double threshold_grey);

}  // namespace cor::tracker

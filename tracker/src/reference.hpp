#pragma once
// The reference (background) frame that each frame is compared with (internal to the tracker).
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "cor/tracker/frame_source.hpp"
#include "cor/tracker/track.hpp"

namespace cor::tracker {

// Per-pixel median of a stack of same-sized single-channel images (overwritten).
cv::Mat per_pixel_median(std::vector<cv::Mat> stack);

// The reference that `options.background` asks for; what was decided and why goes to `warnings`.
// The median reference is rid of a particle that rests in one place (held before its release, at rest
// after the motion) in so many frames that the median holds it: there it takes the frames in which
// the particle is elsewhere.
cv::Mat build_background(const FrameSource& source, const TrackOptions& options, std::vector<std::string>& warnings);

}  // namespace cor::tracker

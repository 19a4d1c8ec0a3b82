#pragma once
// What the particle does in each frame, before any fit (internal to the tracker): held before its
// release, in motion, at rest after it, or gone; and which detections are not the particle of the track.
#include <optional>
#include <vector>

#include "cor/tracker/detect.hpp"

namespace cor::tracker {

struct MotionSpan {
  std::optional<size_t> release;     // index of the last held frame (the release follows it)
  std::optional<size_t> rest_start;  // index of the first frame at rest after the motion
  std::optional<size_t> end;         // index of the last frame of the motion
  std::optional<double> diameter_px;  // the track's particle (median of the consistent detections)
};

// Marks detections unlike the track's particle (kInconsistent: another size, or a jump that no flight
// makes) and sets each detection's phase to held, flight, rest or after_end.
MotionSpan classify_motion(std::vector<Detection>& detections);

}  // namespace cor::tracker

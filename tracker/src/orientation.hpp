#pragma once
// Which way is down in the frames. The tracker's flights, contacts and plate line take gravity along the
// image's +y (down the rows); a camera mounted on its side (common on a drop rig: the fall then spans the
// sensor's long side) or upside down, or a phone video whose rotation is not in the file, gives frames in
// which the particle falls toward a side or the top. The direction is measured from the detections'
// accelerations; the frames are then turned by quarter turns (frame_range.hpp) so that the fall is down the rows.
#include <string>
#include <vector>

#include "cor/tracker/detect.hpp"

namespace cor::tracker {

struct FallDirection {
  bool known = false;        // enough moving frames agree on a direction
  double angle_deg = 0;      // of the median acceleration, from the image's +y toward +x
  int quarter_turns_cw = 0;  // turns of the frames (clockwise) that bring the fall down the rows: 0-3
  size_t windows = 0;        // five-frame windows of the moving particle
  size_t agreeing = 0;       // of which this many share the acceleration that gives the direction
  std::string describe() const;  // e.g. "toward the image's right"
};

// The acceleration that most five-frame windows of the moving particle share (free flight's).
FallDirection fall_direction(const std::vector<Detection>& detections);

}  // namespace cor::tracker

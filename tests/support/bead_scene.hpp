#pragma once
// The generality sweep's high-speed scene (bench/tracker/robustness_sweep.py): a 3 mm bead at 2000 fps
// and 0.1 mm/px (30 px across) dropped 25 mm with COR 0.8, two bounces, then at rest. Shared by the
// tracker tests that render it with one effect added.
#include "cor/tracker/synth.hpp"

namespace cor::test {

inline tracker::SynthCamera high_speed_camera() {
  tracker::SynthCamera camera;
  camera.fps = 2000;
  camera.width = 320;
  camera.height = 360;
  camera.mm_per_px = 0.1;
  camera.format = "bmp";
  return camera;
}

inline tracker::SynthPhysics bead_drop() {
  tracker::SynthPhysics physics;
  physics.diameter_m = 0.003;
  physics.drop_height_m = 0.025;
  physics.cor = tracker::CorLaw::parse("0.8");
  physics.min_rebound_mps = 0.3;  // two bounces, then at rest: keeps the render short
  return physics;
}

}  // namespace cor::test

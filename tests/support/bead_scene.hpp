#pragma once
// The generality sweep's high-speed scene (bench/tracker/robustness_sweep.py): a 3 mm bead at 2000 fps
// and 0.1 mm/px (30 px across) dropped 25 mm with COR 0.8, two bounces, then at rest; and rendering a
// drop and tracking it. Shared by the tracker tests that render a scene with one effect added.
#include <filesystem>
#include <string>

#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"
#include "temp_path.hpp"

namespace cor::test {

struct TrackedRender {
  tracker::SynthTruth truth;
  tracker::TrackResult result;
};

// Renders the drop into a temporary folder (`name`), tracks it with `options` at the camera's frame rate
// (the video file when the camera writes one), and removes the frames.
inline TrackedRender render_and_track(const tracker::SynthPhysics& physics, const tracker::SynthCamera& camera,
                                      tracker::TrackOptions options, const std::string& name) {
  const std::filesystem::path dir = temp_path(name);
  std::filesystem::remove_all(dir);
  tracker::SynthTruth truth = tracker::render_drop_test(physics, camera, dir);
  options.fps = camera.fps;
  auto source = tracker::open_source(camera.format == "mp4" ? dir / "video.mp4" : dir);
  tracker::TrackResult result = tracker::track(*source, options);
  std::filesystem::remove_all(dir);
  return {truth, result};
}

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

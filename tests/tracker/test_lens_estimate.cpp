// Lens distortion estimated from the flights (tracker/src/lens_estimate.cpp) when none is given: the
// held-out checks give only the particle's diameter, and a lens's barrel distortion (k1 -0.05 at the
// frame's corner moves positions by 1-2%) biased the gravity scale by 4.7% and the COR by 0.009 on the
// sweep's 60 fps realistic scene. The reference is the render's truth: its k1 (SynthScene::distortion_k1,
// the same model as LensOptions::k1) and its bounces.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "bead_scene.hpp"
#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"
#include "temp_path.hpp"
#include "truth_match.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;

namespace {
// The sweep's high-speed bead in a taller view (the fall spans more of the lens's field), rendered with
// distortion `k1` and tracked with the diameter as the only hint.
cor::test::TrackedRender render_and_track(double k1, const std::string& name) {
  SynthCamera camera = cor::test::high_speed_camera();
  camera.width = 400;
  camera.height = 480;
  camera.scene.distortion_k1 = k1;
  SynthPhysics physics = cor::test::bead_drop();
  physics.drop_height_m = 0.035;
  TrackOptions options;
  options.diameter_mm = physics.diameter_m * 1000;
  return cor::test::render_and_track(physics, camera, options, "lens_" + name);
}
}  // namespace

TEST(LensEstimate, BarrelDistortionIsFoundFromTheFlightsAndRemoved) {
  const cor::test::TrackedRender o = render_and_track(-0.08, "barrel");
  ASSERT_TRUE(o.result.settings.contains("estimated_distortion_k1"));
  ASSERT_FALSE(o.result.settings["estimated_distortion_k1"].is_null()) << "not found significant";
  // Within 0.008 (a tenth of it): what the flights' ends near the plate and the centroid's pixel-locking
  // (docs/tracker_robustness.md) leave; the COR and speed targets below are the ones that matter.
  EXPECT_NEAR(o.result.settings["estimated_distortion_k1"].get<double>(), -0.08, 0.008);
  int checked = 0;
  for (const auto& t : o.truth.bounces) {
    if (t.rest_after) continue;
    const Bounce* b = cor::test::matching(o.result, t, 2000);
    ASSERT_NE(b, nullptr) << t.t_s;
    EXPECT_NEAR(b->cor, t.cor_image, 0.005) << t.t_s;                 // issue 12's targets
    EXPECT_NEAR(b->v_impact_mps / t.v_impact_mps, 1.0, 0.005) << t.t_s;
    ++checked;
  }
  EXPECT_GE(checked, 2);
}

TEST(LensEstimate, AnUndistortedViewIsLeftAsItIs) {
  const cor::test::TrackedRender o = render_and_track(0, "none");
  ASSERT_TRUE(o.result.settings.contains("estimated_distortion_k1"));
  EXPECT_TRUE(o.result.settings["estimated_distortion_k1"].is_null()) << o.result.settings.dump();
}

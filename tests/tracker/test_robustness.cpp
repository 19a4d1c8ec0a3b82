// Failure modes found by the generality sweep (bench/tracker/robustness_sweep.py, docs/tracker_robustness.md),
// each on a small render with known truth, tracked as the held-out checks run it: the defaults and the
// particle's diameter. Accuracy targets (issue 12): |COR error| <= 0.005 and impact speed within 0.5% at
// high frame rates; the reference is the render's truth (`cor_image`: the image-plane speeds' COR).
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
using Outcome = cor::test::TrackedRender;

// Tracked as the held-out checks run it: the defaults and the particle's diameter.
Outcome render_and_track(const SynthPhysics& physics, const SynthCamera& camera, const std::string& name) {
  TrackOptions options;
  options.diameter_mm = physics.diameter_m * 1000;
  return cor::test::render_and_track(physics, camera, options, "robust_" + name);
}

using cor::test::bead_drop;
using cor::test::high_speed_camera;

// Every true bounce with a flight after it (of at least `shortest_flight_s`) is measured within the
// targets, at least `least` of them.
void expect_bounces_within_targets(const Outcome& o, double fps, double cor_tolerance, double speed_tolerance,
                                   double shortest_flight_s = 0, int least = 2) {
  int checked = 0;
  for (const auto& t : o.truth.bounces) {
    if (t.rest_after || 2 * t.v_rebound_mps / 9.81 < shortest_flight_s) continue;
    const Bounce* b = cor::test::matching(o.result, t, fps);
    ASSERT_NE(b, nullptr) << "bounce at " << t.t_s << " s not measured";
    EXPECT_NEAR(b->cor, t.cor_image, cor_tolerance) << "bounce at " << t.t_s;
    EXPECT_NEAR(b->v_impact_mps / t.v_impact_mps, 1.0, speed_tolerance) << "bounce at " << t.t_s;
    ++checked;
  }
  EXPECT_GE(checked, least);
}
}  // namespace

// A releaser holds the bead in view from frame 0, its chuck reaching out of the image's top edge, and
// retracts upward at the release. The track used to follow the retracting chuck (the whole-frame blob
// it merged with), lose it at the top edge and end there: nothing was measured (exit 1).
TEST(Robustness, ReleaserHoldingTheBeadFromFrameZeroIsNotFollowedAway) {
  SynthCamera camera = high_speed_camera();
  camera.width = 480;  // the sweep's scene
  camera.height = 400;
  camera.scene.hold_frames = 30;
  const Outcome o = render_and_track(bead_drop(), camera, "releaser");
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005);
  EXPECT_FALSE(o.result.analysis.perspective.applied);
}

// A plate seen 3 degrees from above with a faint reflection: the strongest horizontal edge is the plate's
// far edge, 1.7 radii above where the bead's centre touches. The contact used to be "resolved" from that
// line (touch and separation where the flights cross it): speeds 5-22% low, COR 0.16 low.
TEST(Robustness, PlateFarEdgeIsNotTakenForTheTouchLine) {
  SynthCamera camera = high_speed_camera();
  camera.width = 480;  // the sweep's scene, where the far edge is the strongest (a narrower one differs)
  camera.height = 400;
  camera.scene.plate_tilt_deg = 3;
  camera.scene.reflection = 0.15;
  const Outcome o = render_and_track(bead_drop(), camera, "tilted");
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005);
  for (const auto& b : o.result.bounces)
    if (b.measured) { EXPECT_EQ(b.contact_note.rfind("not resolved", 0), 0u) << b.contact_note; }
}

// The same plate with the bead bouncing on until its rebounds are slow (0.12 m/s, 0.7 mm high): the
// detection stops at the plate line, which is the far edge, so from the fifth bounce on (rising less than
// 1.7 radii above it) the bead never showed whole: every frame touched the "plate", no flight was fitted
// and those bounces were lost (4 of 6 measured). Now the flights meeting with the centre below that line
// send the frames through again with the line a radius below the deepest meeting. Reference: the render's
// truth; issue 12's targets.
TEST(Robustness, SlowBouncesOnAPlateSeenFromAboveAreMeasured) {
  SynthCamera camera = high_speed_camera();
  camera.width = 480;
  camera.height = 400;
  camera.scene.plate_tilt_deg = 3;
  camera.scene.reflection = 0.15;
  SynthPhysics physics = bead_drop();
  physics.min_rebound_mps = 0.12;
  const Outcome o = render_and_track(physics, camera, "tilted_slow");
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005, 0, 6);
  ASSERT_TRUE(o.result.plate_y_px.has_value());
  EXPECT_GT(*o.result.plate_y_px, 288 + 15) << "the far edge (row 288) is still taken for the touch line";
}

// A camera rolled by 2 degrees: the plate's edge crosses 11 rows, the row found for it is 3 px above
// the touch at the bead's place, and two contacts used to be "resolved" as lasting 3-4 ms (COR 0.03 low).
TEST(Robustness, RolledCamerasPlateEdgeIsNotTakenForTheTouchLine) {
  SynthCamera camera = high_speed_camera();
  camera.scene.camera_roll_deg = 2;
  SynthPhysics physics = bead_drop();
  physics.min_rebound_mps = 0.15;  // the slow bounces, where the false contact phase was longest
  const Outcome o = render_and_track(physics, camera, "roll");
  // A vertical drop seen rolled by 2 degrees: the image-plane COR is the physical one (truth: cor_image).
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005);
}

// A 30 fps colour video in which the ball comes to rest and then rolls out of view. The rolling frames
// used to count as flight: a contact missed inside the last flight made its fit poor, that fit condemned
// the true contact beside it, and so on down the track: no bounce at all (exit 1). The reference is the
// truth; at 30 fps (9-17 frames a flight) the tolerance is the sweep's 0.01 (its errors: <= 0.001).
// The sweep's phone scenes: a 40 mm ball dropped 0.7 m with COR 0.75, filmed at 30 fps in colour
// (MPEG-4 video, 1/250 s exposure, noise 2).
namespace {
SynthPhysics phone_ball() {
  SynthPhysics physics;
  physics.diameter_m = 0.04;
  physics.drop_height_m = 0.7;
  physics.cor = CorLaw::parse("0.75");
  physics.min_rebound_mps = 0.9;
  return physics;
}

SynthCamera phone_camera(int width, int height, double mm_per_px, int plate_rows) {
  SynthCamera camera;
  camera.fps = 30;
  camera.width = width;
  camera.height = height;
  camera.mm_per_px = mm_per_px;
  camera.plate_rows = plate_rows;
  camera.exposure_s = 0.004;
  camera.noise_sigma = 2;
  camera.format = "mp4";
  camera.scene.colour = true;
  return camera;
}
}  // namespace

TEST(Robustness, BallRollingOutOfViewAtThirtyFpsKeepsItsBounces) {
  const SynthPhysics physics = phone_ball();
  SynthCamera camera = phone_camera(360, 640, 2.8, 80);
  camera.scene.shadow = 0.35;
  camera.scene.rest_frames = 5;
  camera.scene.roll_out_mps = 0.5;
  const Outcome o = render_and_track(physics, camera, "rollout30");
  expect_bounces_within_targets(o, camera.fps, 0.01, 0.01);
  ASSERT_TRUE(o.result.analysis.rest_frame.has_value());
  EXPECT_NEAR(static_cast<double>(*o.result.analysis.rest_frame), static_cast<double>(o.truth.rest_start_frame), 3);
}

// Perspective: a camera 1.2 m away, looking 15 degrees down, the ball coming toward it at 0.05 m/s: its
// image grows by ~13% over the recording and the pixel scale with it. The positions are scaled by the
// apparent size; the reference is `cor_image`, the COR of the orthographic (scale-free) image speeds,
// which differs from the raw image's (cor_image_perspective, 0.69-0.73 here) by the perspective term of
// the motion in depth. Measured: errors 0.002-0.009 with the correction, 0.011-0.041 without (against
// cor_image_perspective and cor_image respectively, the sweep's two runs). Tolerance 0.015: 30 fps.
TEST(Robustness, PerspectiveIsCorrectedFromTheApparentSize) {
  const SynthPhysics physics = phone_ball();
  SynthCamera camera = phone_camera(540, 960, 2.0, 120);
  camera.scene.plate_tilt_deg = 15;
  camera.scene.plate_depth_mm = 400;
  camera.scene.depth_speed_mps = 0.05;
  camera.scene.camera_distance_m = 1.2;
  const Outcome o = render_and_track(physics, camera, "perspective30");
  EXPECT_TRUE(o.result.analysis.perspective.applied);
  EXPECT_GT(o.result.analysis.perspective.size_change, 0.08);
  expect_bounces_within_targets(o, camera.fps, 0.015, 0.03);
}

// A ball large beside its bounces (12 mm, 60 px, dropped 50 mm at 2000 fps): it bounces low for most of
// the recording and covers the same rows in more than half of the frames that the median reference
// samples, so the reference held a ghost of it; the moving ball's image was cut where it overlapped the
// ghost (area down by a third) and 2-9 bogus bounces (COR 0.50, 1.46...) were reported beside the true
// ones. The reference is rebuilt from the frames in which the track puts the ball elsewhere.
TEST(Robustness, LargeBallBouncingLowLeavesNoGhostInTheReference) {
  SynthPhysics physics = bead_drop();
  physics.diameter_m = 0.012;
  physics.drop_height_m = 0.05;
  physics.min_rebound_mps = 0.05;
  SynthCamera camera = high_speed_camera();
  camera.mm_per_px = 0.2;
  camera.width = 450;
  camera.height = 500;
  const Outcome o = render_and_track(physics, camera, "large");
  // The bounces whose rebound flies for 40 ms (80 frames) or more; the last ones, a few frames each, need
  // not be measured.
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005, 0.04, 3);
  // Every measured bounce is a true one.
  for (const auto& b : o.result.bounces) {
    if (!b.measured) continue;
    bool true_one = false;
    for (const auto& t : o.truth.bounces) true_one = true_one || std::abs(t.t_s - b.t_impact_s) < 2.0 / camera.fps;
    EXPECT_TRUE(true_one) << "bogus bounce at " << b.t_impact_s << " s, COR " << b.cor;
  }
}

// A colour phone scene tracked in grey (the ball's grey contrast beats its colour contrast), where the
// ball's shadow on the wall merges with it into a blob about twice its size: the next frame's window,
// sized from the ball alone, cut that blob in every frame, and each frame was searched again whole (286
// of 300 frames of a 480x854 render). The window now holds the last blob's reach. Reference: a frame
// needs a whole search only where there is no track to predict from (the first detections, a lost
// particle): a few per recording; the bounces stay within issue 12's targets.
TEST(Robustness, ShadowMergedWithTheBallDoesNotForceWholeFrameSearches) {
  SynthPhysics physics;
  physics.diameter_m = 0.068;
  physics.density_kg_m3 = 200;
  physics.cor = CorLaw::parse("0.75");
  SynthCamera camera;
  camera.fps = 30;
  camera.width = 480;
  camera.height = 854;
  camera.mm_per_px = 1.522;
  camera.exposure_s = 0.002;
  camera.noise_sigma = 2;
  camera.plate_rows = 71;
  camera.frames = 200;
  camera.start_s = 0;
  camera.format = "bmp";
  camera.scene.colour = true;
  camera.scene.shadow = 0.3;
  physics.drop_height_m = 0.834;  // released in view
  const Outcome o = render_and_track(physics, camera, "merged_shadow");
  ASSERT_EQ(o.result.settings.value("channel", ""), "grey") << "the scene no longer tests a merged grey shadow";
  EXPECT_LT(o.result.full_frame_searches, 10u);
  expect_bounces_within_targets(o, camera.fps, 0.005, 0.005, 0.3, 3);  // flights of 9 frames or more
}

// End to end on rendered drop tests with known truth (cor synth's physics: exact free fall and
// instantaneous impacts). Requirements from issue 2: |COR error| <= 0.005 per bounce, impact speed within
// 0.5% with the scale given, gravity-implied scale within 1%.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"
#include "temp_path.hpp"
#include "truth_match.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;

namespace {
struct Scenario {
  SynthPhysics physics;
  SynthCamera camera;
  TrackOptions options;
};

Scenario small_scenario(double height_m, const std::string& cor, int frames) {
  Scenario s;
  s.physics.drop_height_m = height_m;
  s.physics.cor = CorLaw::parse(cor);
  s.camera.width = 192;
  s.camera.height = 480;
  s.camera.mm_per_px = 0.1;
  s.camera.plate_rows = 40;
  s.camera.frames = frames;
  s.camera.format = "bmp";
  s.options.fps = s.camera.fps;
  s.options.mm_per_px = s.camera.mm_per_px;
  return s;
}

struct Outcome {
  SynthTruth truth;
  TrackResult result;
};

Outcome run(const Scenario& s, const std::string& name) {
  fs::path dir = cor::test::temp_path("truth_" + name);
  fs::remove_all(dir);
  SynthTruth truth = render_drop_test(s.physics, s.camera, dir);
  FolderSource source(dir);
  TrackResult result = track(source, s.options);
  fs::remove_all(dir);
  return {truth, result};
}

using cor::test::matching;

void expect_accurate(const Outcome& o, const Scenario& s, size_t expected_bounces) {
  ASSERT_GE(o.truth.bounces.size(), expected_bounces);
  for (size_t i = 0; i < expected_bounces; ++i) {
    const auto& t = o.truth.bounces[i];
    const Bounce* b = matching(o.result, t, s.camera.fps);
    ASSERT_NE(b, nullptr) << "bounce " << i + 1 << " at " << t.t_s << " s not measured";
    EXPECT_NEAR(b->cor, t.cor, 0.005) << "bounce " << i + 1;
    EXPECT_NEAR(b->v_impact_mps / t.v_impact_mps, 1.0, 0.005) << "bounce " << i + 1;
    EXPECT_NEAR(b->v_rebound_mps / t.v_rebound_mps, 1.0, 0.005) << "bounce " << i + 1;
    // The stated uncertainty must cover the error (6 sigma, with a floor for near-perfect fits).
    EXPECT_LE(std::abs(b->cor - t.cor), 6 * b->cor_std + 2e-4) << "bounce " << i + 1;
    EXPECT_NEAR(b->vx_impact_mps, t.vx_impact_mps, 0.005 * t.v_impact_mps + 1e-3);
    // The renders' impacts are instantaneous (docs/synth.md), which these frame rates cannot resolve: no
    // duration (never a negative one), the reason stated, and the truth's impact inside the gap between
    // the flights' frames that bounds the contact (both it and the fitted contact time lie in it).
    EXPECT_TRUE(std::isnan(b->contact_duration_s)) << "bounce " << i + 1;
    EXPECT_NE(b->contact_note.find("not resolved"), std::string::npos) << "bounce " << i + 1;
    EXPECT_GT(b->contact_gap_s, 0.0) << "bounce " << i + 1;
    EXPECT_LE(b->contact_gap_s, 12 / s.camera.fps) << "bounce " << i + 1;  // the frames within the plate margin
    EXPECT_LT(std::abs(b->t_impact_s - t.t_s), b->contact_gap_s) << "bounce " << i + 1;
  }
  if (s.options.accel_fixed_to_g) return;  // no free acceleration, so no gravity-implied scale
  ASSERT_TRUE(o.result.scale.gravity_mm_per_px.has_value());
  EXPECT_NEAR(*o.result.scale.gravity_mm_per_px / s.camera.mm_per_px, 1.0, 0.01);
}
}  // namespace

TEST(GroundTruth, BackLitNoiseBlurFlickerVignetting) {
  Scenario s = small_scenario(0.30, "0.7", 0);
  s.camera.noise_sigma = 6;
  s.camera.flicker = 0.05;
  s.camera.vignetting = 0.2;
  s.camera.exposure_s = 2e-4;
  s.camera.frames = 200;
  Outcome o = run(s, "backlit");
  expect_accurate(o, s, 1);
}

TEST(GroundTruth, FrontLit) {
  Scenario s = small_scenario(0.15, "0.9", 200);
  s.camera.front_lit = true;
  s.camera.noise_sigma = 5;
  expect_accurate(run(s, "frontlit"), s, 1);
}

TEST(GroundTruth, ObliqueDropWithSeveralBouncesInView) {
  Scenario s = small_scenario(0.02, "logistic:1,0.6,1.0,2.0", 1300);
  s.camera.width = 256;
  s.camera.height = 320;
  s.physics.vx_mps = 0.02;
  s.physics.tangential_factor = 0.8;
  s.camera.start_s = 0.02;  // released above the view
  s.physics.drop_height_m = 0.03;
  s.camera.noise_sigma = 4;
  s.camera.flicker = 0.02;
  Outcome o = run(s, "oblique");
  expect_accurate(o, s, 3);
}

TEST(GroundTruth, SixteenBitTiff) {
  Scenario s = small_scenario(0.10, "0.8", 220);
  s.camera.format = "tiff";
  s.camera.noise_sigma = 5;
  expect_accurate(run(s, "tiff16"), s, 1);
}

TEST(GroundTruth, NoBlankFrameUsesMedianBackground) {
  Scenario s = small_scenario(0.025, "0.8", 400);
  s.camera.start_s = 0;  // the sphere is in view from the first frame
  Outcome o = run(s, "noblank");
  bool warned = false;
  for (const auto& w : o.result.warnings) warned |= w.find("median") != std::string::npos;
  EXPECT_TRUE(warned);
  expect_accurate(o, s, 1);
}

TEST(GroundTruth, ScaleFromDiameterAndFixedGravity) {
  Scenario s = small_scenario(0.20, "0.75", 200);
  s.options.mm_per_px.reset();
  s.options.diameter_mm = 4.0;
  Outcome o = run(s, "diameter");
  ASSERT_TRUE(o.result.scale.diameter_mm_per_px.has_value());
  // A blob's diameter is biased by lighting on real footage; the gravity scale, when known to 0.3%,
  // is used before it (TrackOptions: scale_from automatic).
  const auto& g = o.result.scale;
  const bool gravity_precise = g.gravity_mm_per_px && *g.gravity_std_mm_per_px < 0.003 * *g.gravity_mm_per_px;
  EXPECT_EQ(o.result.scale.used_from, gravity_precise ? "gravity" : "diameter");
  // The blob's second-moment diameter is sub-pixel accurate: the scale within 1%.
  EXPECT_NEAR(*o.result.scale.diameter_mm_per_px / 0.1, 1.0, 0.01);
  s.options.accel_fixed_to_g = true;
  s.options.mm_per_px = 0.1;
  expect_accurate(run(s, "fixed_g"), s, 1);
}

TEST(GroundTruth, ThesisModeIsWorseButRuns) {
  Scenario s = small_scenario(0.30, "0.7", 200);
  s.camera.noise_sigma = 4;
  s.options = TrackOptions::thesis_mode(s.options);
  Outcome o = run(s, "thesis");
  ASSERT_FALSE(o.result.bounces.empty());
  // Finite differences across the bounce mix the two flights: the COR is off by far more than ours.
  const Bounce* b = matching(o.result, o.truth.bounces[0], s.camera.fps);
  ASSERT_NE(b, nullptr);
  EXPECT_GT(std::abs(b->cor - 0.7), 0.005);
}

// Point 11 of issue 12, the contact phase where the frame rate resolves it: a 1.2 mm bead at 50,000 fps
// and 0.02 mm/px whose impact the renderer models as a 0.5 ms linear spring-dashpot contact (25 frames;
// e = 0.8). The reference is the render's truth: its duration, the centre's largest approach beyond the
// touch (44.7 um, 2.2 px) and peak deceleration (1791 m/s^2).
TEST(GroundTruth, ContactPhaseResolvedAtFiftyThousandFramesPerSecond) {
  Scenario s;
  s.physics.diameter_m = 0.0012;
  s.physics.drop_height_m = 0.005;
  s.physics.cor = CorLaw::parse("0.8");
  s.physics.contact_duration_s = 5e-4;
  s.camera.fps = 50000;
  s.camera.width = 96;
  s.camera.height = 160;
  s.camera.mm_per_px = 0.02;
  s.camera.plate_rows = 20;
  s.camera.exposure_s = 1e-5;
  s.camera.format = "bmp";
  s.camera.start_s = 0.020;  // the particle enters from above: the first frame is the reference
  s.camera.frames = 875;     // 8 ms before the touch to 5 ms after the separation
  s.options.fps = s.camera.fps;
  s.options.mm_per_px = s.camera.mm_per_px;
  const Outcome o = run(s, "contact50k");
  ASSERT_EQ(o.truth.bounces.size(), 1u);
  const auto& t = o.truth.bounces[0];
  const Bounce* b = matching(o.result, t, 1 / t.contact_duration_s);  // t_impact_s: inside the contact
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->contact_note.rfind("resolved", 0), 0u) << b->contact_note;
  // One frame interval (2e-5 s, 4%): the touch and separation times come from the fits, the touch row
  // from the plate line and the blob's diameter (whose edge blur biases it by ~0.1 px, 0.4 us here).
  EXPECT_NEAR(b->contact_duration_s, t.contact_duration_s, 1 / s.camera.fps);
  // 0.1 px (2 um, 4.5%): the same diameter bias moves the touch row.
  EXPECT_NEAR(b->max_approach_m, t.max_approach_m, 0.1 * s.camera.mm_per_px / 1000);
  // The curvature of a parabola through the middle half of a half-sine is 8% below its peak (and the
  // dashpot's damping shifts it a little): between 85% and 100% of the truth.
  EXPECT_GT(b->peak_decel_mps2 / t.peak_decel_mps2, 0.85);
  EXPECT_LT(b->peak_decel_mps2 / t.peak_decel_mps2, 1.0);
  // Speeds at the touch and the separation (not where the flights' extrapolations meet, 0.2-0.3 ms
  // inside the contact: that would be +0.003 on the COR).
  EXPECT_NEAR(b->v_impact_mps / t.v_impact_mps, 1.0, 0.001);
  EXPECT_NEAR(b->v_rebound_mps / t.v_rebound_mps, 1.0, 0.001);
  EXPECT_LE(std::abs(b->cor - t.cor), 3 * b->cor_std + 1e-4);
}

// A contact that lasts two frames (1 ms at 2000 fps: a soft particle or plate): the flights meet
// 0.07-0.3 mm beyond the row where the centre touches, 0.25-0.5 ms inside the contact, and taking the
// speeds there put the COR 0.003-0.013 high and the impact speed 0.6-3% high, rising as the bounces
// slow. The speeds are now those where the flights cross the touch row (plate line - radius), once the
// frames between the crossings are seen off the flights. Reference: the render's truth (a linear
// spring-dashpot contact of 1 ms, e = 0.8); the only hint is the diameter, as in the acceptance checks.
TEST(GroundTruth, ContactOfTwoFramesIsMeasuredAtTheTouchRow) {
  Scenario s;
  s.physics.diameter_m = 0.003;
  s.physics.drop_height_m = 0.025;
  s.physics.cor = CorLaw::parse("0.8");
  s.physics.contact_duration_s = 1e-3;
  s.camera.fps = 2000;
  s.camera.width = 160;
  s.camera.height = 400;
  s.camera.mm_per_px = 0.1;
  s.camera.plate_rows = 60;
  s.camera.noise_sigma = 3;
  s.camera.format = "bmp";
  s.camera.frames = 1000;
  s.options.fps = s.camera.fps;
  s.options.diameter_mm = 3.0;
  const Outcome o = run(s, "contact2frames");
  ASSERT_GE(o.truth.bounces.size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    const auto& t = o.truth.bounces[i];
    const Bounce* b = matching(o.result, t, s.camera.fps);
    ASSERT_NE(b, nullptr) << "bounce " << i + 1;
    EXPECT_NEAR(b->cor, t.cor, 0.005) << "bounce " << i + 1;  // issue 12's targets
    EXPECT_NEAR(b->v_impact_mps / t.v_impact_mps, 1.0, 0.005) << "bounce " << i + 1;
    EXPECT_LE(std::abs(b->cor - t.cor), 3 * b->cor_std + 1e-4) << "bounce " << i + 1;
    // From the fits' crossings of the touch row: a tenth of the duration covers the touch row's
    // uncertainty (0.4 px, 0.06 ms at the slowest of these bounces).
    EXPECT_NEAR(b->contact_duration_s, t.contact_duration_s, 0.1 * t.contact_duration_s) << "bounce " << i + 1;
    EXPECT_TRUE(std::isnan(b->max_approach_m)) << "bounce " << i + 1 << ": two frames cannot give the approach";
  }
}

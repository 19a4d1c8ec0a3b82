// Which way is down (tracker/src/orientation.cpp): a camera on its side or upside down, or a phone video
// without its rotation in the file, stores frames in which the particle falls toward a side or the top.
// References: made-up detections on an exact bouncing path whose fall direction is known; a render whose
// frames are turned on disk, whose measurements must be those of the upright frames (turning back by
// quarter turns is exact) and the render's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <vector>

#include "bead_scene.hpp"
#include "cor/tracker/detect.hpp"
#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"
#include "orientation.hpp"
#include "temp_path.hpp"
#include "truth_match.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;

namespace {
// Fall (along the path) of a ball dropped from rest with restitution e on a floor `drop` px below, in
// px at time t (gravity g px/s^2): bounces until the rebound is slower than a tenth of the first impact.
double fallen(double t, double drop, double g, double e) {
  double v = std::sqrt(2 * g * drop), start = std::sqrt(2 * drop / g);
  if (t <= start) return 0.5 * g * t * t;
  for (double v_out = e * v; v_out > 0.1 * v; v_out *= e) {
    const double flight = 2 * v_out / g;
    const double s = t - start;
    if (s <= flight) return drop - v_out * s + 0.5 * g * s * s;
    start += flight;
  }
  return drop;  // at rest on the floor
}

// Detections of that path at `fps` with centroid noise `noise_px`, the fall pointing `angle_deg` from
// the image's +y toward +x, drifting sideways at `drift` px/s, then `rest_frames` frames at rest.
std::vector<Detection> bouncing(double fps, double angle_deg, double noise_px, long frames, double drift = 0) {
  const double g = 28000;  // px/s^2: gravity at 0.35 mm/px, a phone's scale
  const double a = angle_deg * M_PI / 180, down_x = std::sin(a), down_y = std::cos(a);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, noise_px);
  std::vector<Detection> dets;
  for (long f = 0; f < frames; ++f) {
    const double t = f / fps, along = fallen(t, 1200, g, 0.7), side = drift * t;
    Detection d;
    d.frame = f;
    d.t_s = t;
    d.found = true;
    d.x_px = 1000 + along * down_x + side * down_y + noise(rng);
    d.y_px = 300 + along * down_y - side * down_x + noise(rng);
    d.diameter_px = 60;
    dets.push_back(d);
  }
  return dets;
}
}  // namespace

TEST(Orientation, FallDirectionOfABouncingBallAtAPhonesFrameRate) {
  // 30 fps: five bounces in 90 frames, half the five-frame windows span a contact.
  const struct { double angle; int turns; } cases[] = {{0, 0}, {90, 1}, {180, 2}, {-90, 3}, {20, 0}, {-75, 3}};
  for (const auto& c : cases) {
    const FallDirection fall = fall_direction(bouncing(30, c.angle, 0.3, 90, 400));
    ASSERT_TRUE(fall.known) << c.angle;
    EXPECT_EQ(fall.quarter_turns_cw, c.turns) << c.angle;
    EXPECT_NEAR(std::remainder(fall.angle_deg - c.angle, 360), 0, 2) << c.angle;
  }
}

TEST(Orientation, FallDirectionAtAHighSpeedCamerasFrameRate) {
  // 4000 fps: gravity's curvature over 5 frames (0.002 px) is far below the 0.05 px noise; windows of
  // frames 4 ms apart see it. The ball then rests for 2000 frames: no acceleration, no direction.
  std::vector<Detection> dets = bouncing(4000, 90, 0.05, 6000);
  const FallDirection fall = fall_direction(dets);
  ASSERT_TRUE(fall.known);
  EXPECT_EQ(fall.quarter_turns_cw, 1);
  EXPECT_NEAR(fall.angle_deg, 90, 2);
}

TEST(Orientation, ParticleThatOnlyRestsOrRollsGivesNoDirection) {
  std::vector<Detection> dets;
  for (long f = 0; f < 300; ++f) {
    Detection d;
    d.frame = f;
    d.t_s = f / 30.0;
    d.found = true;
    d.x_px = 200 + (f > 100 ? 15.0 * (f - 100) - 0.02 * (f - 100) * (f - 100) : 0);  // rolls, slowing
    d.y_px = 900;
    d.diameter_px = 60;
    dets.push_back(d);
  }
  EXPECT_FALSE(fall_direction(dets).known);
}

namespace {
// The sweep's high-speed bead (bead_scene.hpp), with shadows.
SynthTruth render_bead(const fs::path& dir) {
  SynthCamera camera = cor::test::high_speed_camera();
  camera.scene.shadow = 0.3;
  fs::remove_all(dir);
  return render_drop_test(cor::test::bead_drop(), camera, dir);
}

TrackResult track_folder(const fs::path& dir, std::optional<int> turns = std::nullopt) {
  TrackOptions options;
  options.fps = 2000;
  options.diameter_mm = 3;
  options.quarter_turns_cw = turns;
  return track(*open_source(dir), options);
}
}  // namespace

TEST(Orientation, CameraOnItsSideIsTurnedBackAndMeasuresAsUpright) {
  const fs::path upright = cor::test::temp_path("orientation_upright"), side = cor::test::temp_path("orientation_side");
  const SynthTruth truth = render_bead(upright);
  fs::remove_all(side);
  fs::create_directories(side);
  for (const auto& entry : fs::directory_iterator(upright)) {
    if (entry.path().extension() != ".bmp") continue;
    cv::Mat frame = cv::imread(entry.path().string(), cv::IMREAD_UNCHANGED), turned;
    cv::rotate(frame, turned, cv::ROTATE_90_CLOCKWISE);  // the fall now points to the image's left
    cv::imwrite((side / entry.path().filename()).string(), turned);
  }
  const TrackResult a = track_folder(upright), b = track_folder(side);
  EXPECT_EQ(b.settings.value("quarter_turns_cw", -1), 3);
  ASSERT_EQ(a.bounces.size(), b.bounces.size());
  int checked = 0;
  for (size_t i = 0; i < a.bounces.size(); ++i) {
    EXPECT_EQ(a.bounces[i].measured, b.bounces[i].measured) << i;
    if (!a.bounces[i].measured) continue;
    EXPECT_DOUBLE_EQ(a.bounces[i].cor, b.bounces[i].cor) << i;
    EXPECT_DOUBLE_EQ(a.bounces[i].v_impact_mps, b.bounces[i].v_impact_mps) << i;
    ++checked;
  }
  EXPECT_GE(checked, 2);
  for (const auto& t : truth.bounces) {
    if (t.rest_after) continue;
    const Bounce* m = cor::test::matching(b, t, 2000);
    ASSERT_NE(m, nullptr) << t.t_s;
    EXPECT_NEAR(m->cor, t.cor_image, 0.005) << t.t_s;  // issue 12's accuracy target
  }
  // Kept as stored when told so (--rotate 0): the fall is across the rows, and no bounce comes out right.
  const TrackResult kept = track_folder(side, 0);
  EXPECT_EQ(kept.settings.value("quarter_turns_cw", -1), 0);
  const auto close_to_truth = [&](const TrackResult& r) {
    int n = 0;
    for (const auto& t : truth.bounces) {
      const Bounce* m = t.rest_after ? nullptr : cor::test::matching(r, t, 2000);
      n += m && m->measured && std::abs(m->cor - t.cor_image) <= 0.005;
    }
    return n;
  };
  EXPECT_EQ(close_to_truth(kept), 0);
  EXPECT_EQ(close_to_truth(b), checked);
  fs::remove_all(upright);
  fs::remove_all(side);
}

// Ballistic fits against exact parabolas: parameters, speed at a level (v^2 = v0^2 + 2 a dy), outliers.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cor/tracker/ballistic.hpp"

using namespace cor::tracker;

namespace {
std::vector<FitPoint> parabola(double y0, double v0, double a, int n, double dt, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> e(0, noise);
  std::vector<FitPoint> pts;
  for (int i = 0; i < n; ++i) {
    double t = i * dt;
    pts.push_back({t, 10 + 3 * t, y0 + v0 * t + 0.5 * a * t * t + e(rng)});
  }
  return pts;
}
}  // namespace

TEST(Ballistic, RecoversParabolaWithinItsStandardErrors) {
  // g = 9.81 m/s^2 at 0.09 mm/px is 109000 px/s^2; 4000 fps; 0.05 px noise.
  const double a = 9.81 / 0.09e-3, v0 = 12000, y0 = 100;
  auto pts = parabola(y0, v0, a, 60, 1 / 4000.0, 0.05, 1);
  auto fit = fit_ballistic(pts, std::nullopt);
  ASSERT_TRUE(fit);
  EXPECT_NEAR(fit->p[2], a, 4 * std::sqrt(fit->cov(2, 2)));
  EXPECT_NEAR(fit->vy(0), v0, 4 * fit->at_time(0).v_std);
  EXPECT_NEAR(fit->vx, 3, 1e-6);
  EXPECT_NEAR(fit->rms_px, 0.05, 0.015);
}

TEST(Ballistic, SpeedAtLevelIsExactForExactData) {
  const double a = 100000, v0 = 5000, y0 = 0;
  auto fit = fit_ballistic(parabola(y0, v0, a, 20, 2.5e-4, 0, 1), std::nullopt);
  ASSERT_TRUE(fit);
  const double level = 600;
  auto at = fit->at_level(level, true);
  ASSERT_TRUE(at);
  EXPECT_NEAR(at->v, std::sqrt(v0 * v0 + 2 * a * (level - y0)), 1e-6);
  EXPECT_NEAR(fit->y(at->t), level, 1e-6);
  EXPECT_FALSE(fit->at_level(-1e6, true));  // never reached
}

TEST(Ballistic, RejectsOutliersAndFixedAcceleration) {
  const double a = 100000;
  auto pts = parabola(50, -8000, a, 40, 2.5e-4, 0.03, 2);
  pts[13].y += 5;  // a merged or mis-detected frame
  std::vector<bool> inlier;
  auto fit = fit_ballistic(pts, std::nullopt, &inlier);
  ASSERT_TRUE(fit);
  EXPECT_FALSE(inlier[13]);
  EXPECT_NEAR(fit->p[2], a, 4 * std::sqrt(fit->cov(2, 2)));
  auto fixed = fit_ballistic(pts, a);
  ASSERT_TRUE(fixed);
  EXPECT_TRUE(fixed->accel_fixed);
  EXPECT_EQ(fixed->p[2], a);
  EXPECT_EQ(fixed->cov(2, 2), 0.0);
  EXPECT_FALSE(fit_ballistic(parabola(0, 0, a, 3, 1e-3, 0, 1), std::nullopt));  // too few points
}

TEST(Ballistic, FitsMeetAtTheContact) {
  // Falling into y = 0 at t = 0.01 with 2000 px/s; rebound at 1200 px/s from the same point.
  const double a = 100000, tc = 0.01;
  std::vector<FitPoint> before, after;
  for (int i = 0; i < 30; ++i) {
    double t = tc - 0.0005 - i * 2.5e-4;
    before.push_back({t, 0, 2000 * (t - tc) + 0.5 * a * (t - tc) * (t - tc)});
    double s = tc + 0.0005 + i * 2.5e-4;
    after.push_back({s, 0, -1200 * (s - tc) + 0.5 * a * (s - tc) * (s - tc)});
  }
  auto f1 = fit_ballistic(before, std::nullopt), f2 = fit_ballistic(after, std::nullopt);
  ASSERT_TRUE(f1 && f2);
  auto t = meeting_time(*f1, *f2);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, tc, 1e-9);
}

// The synthetic drop test's physics against closed forms: free fall v = sqrt(2 g h), rebound e v,
// apex (e v)^2 / 2g, drag slows the fall; and the COR laws.
#include <gtest/gtest.h>

#include <cmath>

#include "cor/common/error.hpp"
#include "cor/tracker/synth.hpp"

using namespace cor::tracker;

TEST(Synth, FreeFallAndBouncesMatchClosedForms) {
  SynthPhysics p;
  p.drop_height_m = 0.2;
  p.cor = CorLaw::parse("0.8");
  DropTrajectory traj(p, 1.0);
  ASSERT_GE(traj.bounces().size(), 2u);
  const double v = std::sqrt(2 * 9.81 * 0.2);
  EXPECT_NEAR(traj.bounces()[0].v_impact_mps, v, 1e-9);
  EXPECT_NEAR(traj.bounces()[0].t_s, std::sqrt(2 * 0.2 / 9.81), 1e-9);
  EXPECT_NEAR(traj.bounces()[0].v_rebound_mps, 0.8 * v, 1e-9);
  EXPECT_NEAR(traj.bounces()[1].v_impact_mps, 0.8 * v, 1e-9);  // no drag: returns with the same speed
  double apex_t = traj.bounces()[0].t_s + 0.8 * v / 9.81;
  EXPECT_NEAR(traj.state_at(apex_t)[1] - p.diameter_m / 2, std::pow(0.8 * v, 2) / (2 * 9.81), 1e-9);
  EXPECT_NEAR(traj.state_at(apex_t)[3], 0.0, 1e-9);
}

TEST(Synth, AirDragSlowsTheFall) {
  SynthPhysics p;
  p.drop_height_m = 1.5;
  p.air_drag = true;
  DropTrajectory traj(p, 1.0);
  ASSERT_FALSE(traj.bounces().empty());
  double vacuum = std::sqrt(2 * 9.81 * 1.5);
  double v = traj.bounces()[0].v_impact_mps;
  EXPECT_LT(v, vacuum);
  // A 4 mm glass bead's terminal speed is ~ 16 m/s, so 1.5 m costs a few percent.
  EXPECT_GT(v, 0.95 * vacuum);
}

TEST(Synth, CorLaws) {
  EXPECT_DOUBLE_EQ(CorLaw::parse("0.7")(3.0), 0.7);
  auto logistic = CorLaw::parse("logistic:1,0.5,2,2");
  EXPECT_DOUBLE_EQ(logistic(2.0), 0.75);  // at v = C3 the logistic is half way
  auto points = CorLaw::parse("points:1:0.9,3:0.7");
  EXPECT_DOUBLE_EQ(points(2.0), 0.8);
  EXPECT_DOUBLE_EQ(points(0.5), 0.9);
  EXPECT_THROW(CorLaw::parse("1.2"), cor::UsageError);
  EXPECT_THROW(CorLaw::parse("logistic:1,2"), cor::UsageError);
}

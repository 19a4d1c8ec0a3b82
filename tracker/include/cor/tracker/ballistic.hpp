#pragma once
// A free-flight segment's model in image coordinates: y(t) = y0 + v0 (t - t_ref) + a (t - t_ref)^2 / 2
// (a free, or fixed once the scale makes g known in px/s^2) and x(t) = x0 + vx (t - t_ref).
#include <Eigen/Core>
#include <optional>
#include <vector>

namespace cor::tracker {

struct FitPoint {
  double t, x, y;
};

struct SpeedAt {
  double t;          // when the fit passes the level
  double v;          // dy/dt there, px/s (image y is down: > 0 falling)
  double v_std;      // from the fit's covariance (delta method)
};

struct BallisticFit {
  double t_ref = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();    // y0 px, v0 px/s, a px/s^2
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // of p; zero row/column for a fixed acceleration
  double x0 = 0, vx = 0, vx_std = 0;
  double rms_px = 0;
  int points = 0;
  double t_first = 0, t_last = 0;
  bool accel_fixed = false;

  double y(double t) const;
  double vy(double t) const;
  // Where the fit reaches y = level: falling through it when `falling`, else rising from it.
  std::optional<SpeedAt> at_level(double level, bool falling) const;
  // dy/dt at time t with its standard error.
  SpeedAt at_time(double t) const;
};

// Least squares with iterative rejection of outliers (> 4 robust sigmas); `inlier` marks the points kept.
// Needs at least 4 points (3 with a fixed acceleration); returns nothing otherwise.
std::optional<BallisticFit> fit_ballistic(const std::vector<FitPoint>& points, std::optional<double> fixed_accel,
                                          std::vector<bool>* inlier = nullptr);

// Where two fits meet between the end of `before` and the start of `after` (the contact when no contact
// height is known).
std::optional<double> meeting_time(const BallisticFit& before, const BallisticFit& after);

}  // namespace cor::tracker

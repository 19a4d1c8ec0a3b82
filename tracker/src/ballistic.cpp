#include "cor/tracker/ballistic.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace cor::tracker {

double BallisticFit::y(double t) const {
  double tau = t - t_ref;
  return p[0] + p[1] * tau + 0.5 * p[2] * tau * tau;
}

double BallisticFit::vy(double t) const { return p[1] + p[2] * (t - t_ref); }

SpeedAt BallisticFit::at_time(double t) const {
  Eigen::Vector3d grad(0.0, 1.0, t - t_ref);
  return {t, vy(t), std::sqrt(std::max(0.0, grad.dot(cov * grad)))};
}

std::optional<SpeedAt> BallisticFit::at_level(double level, bool falling) const {
  const double y0 = p[0], v0 = p[1], a = p[2];
  const double v2 = v0 * v0 + 2 * a * (level - y0);
  if (v2 <= 0) return std::nullopt;
  // v^2 = v0^2 + 2 a (level - y0): falling through the level means dy/dt > 0 (image y is down).
  const double v = falling ? std::sqrt(v2) : -std::sqrt(v2);
  const double tau = std::abs(a) > 1e-12 ? (v - v0) / a : (level - y0) / v0;
  Eigen::Vector3d grad(-a / v, v0 / v, (level - y0) / v);
  return SpeedAt{t_ref + tau, v, std::sqrt(std::max(0.0, grad.dot(cov * grad)))};
}

namespace {
struct Solved {
  BallisticFit fit;
  std::vector<double> residuals;
};

Solved solve(const std::vector<FitPoint>& pts, const std::vector<bool>& use, std::optional<double> fixed_accel) {
  Solved s;
  BallisticFit& f = s.fit;
  int n = 0;
  double t_sum = 0;
  for (size_t i = 0; i < pts.size(); ++i)
    if (use[i]) ++n, t_sum += pts[i].t;
  f.t_ref = t_sum / n;
  f.points = n;
  f.accel_fixed = fixed_accel.has_value();
  const int k = fixed_accel ? 2 : 3;
  Eigen::MatrixXd X(n, k);
  Eigen::VectorXd y(n), x(n);
  f.t_first = 1e300, f.t_last = -1e300;
  for (size_t i = 0, r = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    double tau = pts[i].t - f.t_ref;
    X(r, 0) = 1;
    X(r, 1) = tau;
    if (!fixed_accel) X(r, 2) = 0.5 * tau * tau;
    y[r] = pts[i].y - (fixed_accel ? 0.5 * *fixed_accel * tau * tau : 0.0);
    x[r] = pts[i].x;
    f.t_first = std::min(f.t_first, pts[i].t);
    f.t_last = std::max(f.t_last, pts[i].t);
    ++r;
  }
  Eigen::MatrixXd XtX = X.transpose() * X;
  Eigen::LDLT<Eigen::MatrixXd> ldlt(XtX);
  Eigen::VectorXd beta = ldlt.solve(X.transpose() * y);
  Eigen::MatrixXd XtX_inv = ldlt.solve(Eigen::MatrixXd::Identity(k, k));
  double ssr = (y - X * beta).squaredNorm();
  double sigma2 = n > k ? ssr / (n - k) : 0.0;
  f.p << beta[0], beta[1], fixed_accel ? *fixed_accel : beta[2];
  f.cov.setZero();
  f.cov.topLeftCorner(k, k) = sigma2 * XtX_inv;
  f.rms_px = std::sqrt(ssr / n);

  Eigen::MatrixXd Xl = X.leftCols(2);
  Eigen::LDLT<Eigen::MatrixXd> ldlt_x(Xl.transpose() * Xl);
  Eigen::VectorXd bx = ldlt_x.solve(Xl.transpose() * x);
  double ssr_x = (x - Xl * bx).squaredNorm();
  Eigen::MatrixXd Xl_inv = ldlt_x.solve(Eigen::MatrixXd::Identity(2, 2));
  f.x0 = bx[0];
  f.vx = bx[1];
  f.vx_std = n > 2 ? std::sqrt(ssr_x / (n - 2) * Xl_inv(1, 1)) : 0.0;

  for (const auto& pt : pts) s.residuals.push_back(pt.y - f.y(pt.t));
  return s;
}
}  // namespace

std::optional<BallisticFit> fit_ballistic(const std::vector<FitPoint>& pts, std::optional<double> fixed_accel,
                                          std::vector<bool>* inlier) {
  const size_t min_points = fixed_accel ? 3 : 4;
  std::vector<bool> use(pts.size(), true);
  if (pts.size() < min_points) return std::nullopt;
  Solved s = solve(pts, use, fixed_accel);
  for (int round = 0; round < 4; ++round) {
    std::vector<double> abs_res;
    for (size_t i = 0; i < pts.size(); ++i)
      if (use[i]) abs_res.push_back(std::abs(s.residuals[i]));
    std::nth_element(abs_res.begin(), abs_res.begin() + abs_res.size() / 2, abs_res.end());
    // Robust sigma from the median absolute residual, floored so that a perfect fit keeps its points.
    double sigma = std::max(1.4826 * abs_res[abs_res.size() / 2], 0.02);
    std::vector<bool> next(pts.size());
    size_t kept = 0;
    for (size_t i = 0; i < pts.size(); ++i) kept += (next[i] = std::abs(s.residuals[i]) <= 4 * sigma);
    if (next == use || kept < min_points) break;
    use = next;
    s = solve(pts, use, fixed_accel);
  }
  if (inlier) *inlier = use;
  return s.fit;
}

std::optional<double> meeting_time(const BallisticFit& before, const BallisticFit& after) {
  // Solve before.y(t) - after.y(t) = 0 as a quadratic in t around the gap's middle.
  const double tm = 0.5 * (before.t_last + after.t_first);
  auto coeffs = [&](const BallisticFit& f) {
    double tau = tm - f.t_ref;
    return Eigen::Vector3d(f.p[0] + f.p[1] * tau + 0.5 * f.p[2] * tau * tau, f.p[1] + f.p[2] * tau, 0.5 * f.p[2]);
  };
  Eigen::Vector3d d = coeffs(before) - coeffs(after);  // c0 + c1 s + c2 s^2, s = t - tm
  std::vector<double> roots;
  if (std::abs(d[2]) < 1e-12 * std::max(1.0, std::abs(d[1]))) {
    if (std::abs(d[1]) > 0) roots.push_back(-d[0] / d[1]);
  } else {
    double disc = d[1] * d[1] - 4 * d[2] * d[0];
    if (disc < 0) return std::nullopt;
    roots.push_back((-d[1] + std::sqrt(disc)) / (2 * d[2]));
    roots.push_back((-d[1] - std::sqrt(disc)) / (2 * d[2]));
  }
  const double half_gap = 0.5 * (after.t_first - before.t_last);
  std::optional<double> best;
  for (double s : roots)
    if (std::abs(s) <= half_gap * 1.5 + 1e-12 && (!best || std::abs(s) < std::abs(*best - tm))) best = tm + s;
  return best;
}

}  // namespace cor::tracker

#include "lens_estimate.hpp"

#include <algorithm>
#include <cmath>

#include "lens.hpp"

namespace cor::tracker {
namespace {

struct Misfit {
  double rss = 0;  // sum of squared residuals of the flights' fits, px^2
  double dof = 0;  // points minus fitted parameters
  double mean_square() const { return dof > 0 ? rss / dof : INFINITY; }
};

Misfit flights_misfit(const std::vector<Detection>& measured, cv::Size image, const AnalysisOptions& options, double k1) {
  std::vector<Detection> dets = measured;
  LensOptions lens;
  lens.k1 = k1;
  undistort_detections(lens, image, dets);
  const TrajectoryAnalysis analysis = analyse_trajectory(dets, options);
  // Only the frames more than a radius above the flight's lowest: next to a contact the particle's
  // image may merge with its reflection or shadow on the plate, which bends a flight's end as no lens does.
  const double margin = 0.5 * analysis.diameter_px.value_or(0);
  Misfit m;
  for (const Segment& s : analysis.segments) {
    if (!s.fit) continue;
    double lowest = -INFINITY;
    for (size_t i : s.members) lowest = std::max(lowest, dets[i].y_px);
    int used = 0;
    for (size_t i : s.members) {
      if (!dets[i].usable() || (dets[i].flags & kFitOutlier) || dets[i].y_px > lowest - margin) continue;
      const double r = dets[i].y_px - s.fit->y(dets[i].t_s);
      m.rss += r * r;
      ++used;
    }
    if (used >= 6) m.dof += used - (s.fit->accel_fixed ? 2 : 3);
  }
  return m;
}
}  // namespace

DistortionEstimate estimate_radial_distortion(const std::vector<Detection>& detections, cv::Size image,
                                              const AnalysisOptions& options) {
  DistortionEstimate e;
  const Misfit none = flights_misfit(detections, image, options, 0);
  if (!(none.dof >= 12) || !(none.rss > 0)) return e;  // too few flight points to tell a curvature
  // A grid over the k1 of real lenses (phones and machine-vision lenses rarely exceed 0.3 in this
  // normalisation), then golden-section steps inside the best cell. The misfit is compared per degree of
  // freedom: a k1 may change which frames a fit keeps.
  constexpr double kRange = 0.3, kCell = 0.025;
  double best = 0, best_ms = none.mean_square();
  for (double k = -kRange; k <= kRange + 1e-9; k += kCell) {
    const double ms = flights_misfit(detections, image, options, k).mean_square();
    if (ms < best_ms) best = k, best_ms = ms;
  }
  double lo = best - kCell, hi = best + kCell;
  const double phi = (std::sqrt(5.0) - 1) / 2;
  double a = hi - phi * (hi - lo), b = lo + phi * (hi - lo);
  double fa = flights_misfit(detections, image, options, a).mean_square();
  double fb = flights_misfit(detections, image, options, b).mean_square();
  for (int step = 0; step < 14; ++step) {
    if (fa < fb) hi = b, b = a, fb = fa, a = hi - phi * (hi - lo), fa = flights_misfit(detections, image, options, a).mean_square();
    else lo = a, a = b, fa = fb, b = lo + phi * (hi - lo), fb = flights_misfit(detections, image, options, b).mean_square();
  }
  const double k = 0.5 * (lo + hi);
  const Misfit fitted = flights_misfit(detections, image, options, k);
  const double sigma2 = fitted.mean_square();
  e.k1 = k;
  e.points = static_cast<size_t>(fitted.dof);
  e.rms_before_px = std::sqrt(none.mean_square());
  e.rms_after_px = std::sqrt(sigma2);
  e.f_statistic = (none.mean_square() - sigma2) * fitted.dof / sigma2;
  // The standard error from the misfit's curvature: RSS(k) ~ RSS(k1) + (k - k1)^2 RSS'' / 2, and a
  // change of sigma^2 in RSS is one standard error.
  const double h = 0.005;
  const double up = flights_misfit(detections, image, options, k + h).rss, down = flights_misfit(detections, image, options, k - h).rss;
  const double curvature = (up - 2 * fitted.rss + down) / (h * h);
  e.k1_std = curvature > 0 ? std::sqrt(2 * sigma2 / curvature) : INFINITY;
  // Applied when one parameter explains far more than noise (F > 30, beyond any tail of F(1, n)), the
  // residuals drop by a tenth at least, and it is not at the end of the range searched.
  e.significant = e.f_statistic > 30 && e.rms_after_px < 0.9 * e.rms_before_px && std::abs(k) < kRange - kCell &&
                  std::abs(k) > 3 * e.k1_std;
  return e;
}

}  // namespace cor::tracker

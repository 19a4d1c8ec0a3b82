#include "orientation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "cor/common/error.hpp"
#include "median.hpp"

namespace cor::tracker {
namespace {

// Least-squares second derivative of five equally spaced samples (orthogonal polynomial weights
// (k^2 - 2) / 14 give the quadratic coefficient), per frame interval squared.
double second_derivative(const double* v) {
  return 2 * (2 * v[0] - v[1] - 2 * v[2] - v[3] + 2 * v[4]) / 14.0;
}

}  // namespace

std::string FallDirection::describe() const {
  static const char* names[] = {"down the image", "toward the image's left", "toward the image's top",
                                "toward the image's right"};
  // The fall points where a clockwise turn of quarter_turns_cw brings it down: 1 turn for a fall to the
  // right (a clockwise quarter turn takes +x to +y), 3 for one to the left.
  static const int by_turns[] = {0, 3, 2, 1};
  return names[by_turns[quarter_turns_cw]];
}

FallDirection fall_direction(const std::vector<Detection>& detections) {
  // Windows of five frames `stride` apart, about 4 ms at high frame rates: there gravity's curvature
  // over a few frames is below the centroid noise, while a window of 16 ms still spans few contacts.
  std::vector<double> intervals;
  for (size_t i = 1; i < detections.size(); ++i)
    if (detections[i].frame == detections[i - 1].frame + 1) intervals.push_back(detections[i].t_s - detections[i - 1].t_s);
  const double dt = intervals.empty() ? 0 : *median_of(intervals);
  const long stride = dt > 0 ? std::max(1L, std::lround(0.004 / dt)) : 1;
  std::vector<double> ax, ay;
  for (size_t i = 0; i < detections.size(); ++i) {
    const Detection* w[5];
    size_t at = i;
    bool complete = true;
    for (int k = 0; k < 5 && complete; ++k) {
      // Detections are in frame order, one per frame read: step forward to frame w0 + k * stride.
      const long wanted = detections[i].frame + k * stride;
      while (at < detections.size() && detections[at].frame < wanted) ++at;
      complete = at < detections.size() && detections[at].frame == wanted && detections[at].found &&
                 (detections[at].flags & kUnreadable) == 0;
      if (complete) w[k] = &detections[at];
    }
    if (!complete) continue;
    // A particle held, at rest or rolling slowly has no measurable acceleration: its windows would pull
    // the median to zero. Moving: more than a few pixels and a quarter of its diameter in the window.
    const double moved = std::hypot(w[4]->x_px - w[0]->x_px, w[4]->y_px - w[0]->y_px);
    if (!(moved > std::max(4.0, 0.25 * w[2]->diameter_px))) continue;
    const double x[5] = {w[0]->x_px, w[1]->x_px, w[2]->x_px, w[3]->x_px, w[4]->x_px};
    const double y[5] = {w[0]->y_px, w[1]->y_px, w[2]->y_px, w[3]->y_px, w[4]->y_px};
    ax.push_back(second_derivative(x));
    ay.push_back(second_derivative(y));
  }
  FallDirection fall;
  fall.windows = ax.size();
  if (fall.windows < 8) return fall;
  // Free flight gives every window the same acceleration, gravity's; a window spanning a contact gives
  // one many times larger, the other way, and different from window to window (a median of the
  // components would be pulled toward zero by them: at 30 fps half the windows span a contact). So the
  // fall is the densest cluster: the window with the most others within a quarter of its magnitude.
  size_t best = 0, best_count = 0;
  const size_t step = std::max<size_t>(1, ax.size() / 1500);  // at most ~1500^2 comparisons
  for (size_t i = 0; i < ax.size(); i += step) {
    const double magnitude = std::hypot(ax[i], ay[i]);
    if (!(magnitude > 0.5)) continue;  // below the centroid noise of a 5-frame window
    size_t count = 0;
    for (size_t k = 0; k < ax.size(); ++k) count += std::hypot(ax[k] - ax[i], ay[k] - ay[i]) < 0.25 * magnitude;
    if (count > best_count) best = i, best_count = count;
  }
  if (best_count < 8 || 5 * best_count < ax.size()) return fall;  // no direction that a fifth of them share
  double mx = 0, my = 0;
  const double magnitude = std::hypot(ax[best], ay[best]);
  for (size_t k = 0; k < ax.size(); ++k)
    if (std::hypot(ax[k] - ax[best], ay[k] - ay[best]) < 0.25 * magnitude) mx += ax[k], my += ay[k];
  fall.agreeing = best_count;
  fall.known = true;
  fall.angle_deg = std::atan2(mx, my) * 180 / std::numbers::pi;
  // Turned only when the fall is nearer a side or the top than the bottom by a margin: a camera rolled by
  // less than 60 degrees keeps its frames (the analysis handles a small roll itself).
  const double a = fall.angle_deg;
  if (std::abs(a) < 60) fall.quarter_turns_cw = 0;
  else if (a >= 60 && a < 120) fall.quarter_turns_cw = 1;    // toward +x: a clockwise quarter turn
  else if (a <= -60 && a > -120) fall.quarter_turns_cw = 3;  // toward -x
  else if (std::abs(a) >= 150) fall.quarter_turns_cw = 2;
  else fall.known = false;  // 120-150 degrees: no quarter turn is right
  return fall;
}

}  // namespace cor::tracker

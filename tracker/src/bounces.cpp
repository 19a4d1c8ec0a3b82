#include "cor/tracker/bounces.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "bounce_fit.hpp"
#include "cor/common/strings.hpp"
#include "median.hpp"
#include "phases.hpp"

namespace cor::tracker {

namespace {

void add_flag(std::string& flags, const std::string& flag) {
  if (!flags.empty()) flags += '|';
  flags += flag;
}

// Contacts are the lowest points (local maxima of image y) of the motion, where the particle had come
// down from well above: impossible in free flight, where y is convex in time. The rows differ from
// bounce to bounce when the plate is seen from above and the particle moves in depth.
struct ContactFinder {
  const std::vector<Detection>& dets;
  std::vector<size_t> found;  // detections of the moving particle, in frame order
  double prominence_px;       // how far above it the particle must have been before

  static bool in_motion(const Detection& d) {
    return d.found && (d.flags & (kInconsistent | kUnreadable)) == 0 && (d.phase == Phase::flight || d.phase == Phase::contact);
  }

  std::vector<size_t> candidates() const {
    std::vector<size_t> maxima;  // positions in `found`
    for (size_t k = 1; k + 1 < found.size(); ++k) {
      double y = dets[found[k]].y_px, prev = dets[found[k - 1]].y_px, next = dets[found[k + 1]].y_px;
      if (y >= prev && y > next) maxima.push_back(k);
    }
    // A contact stands out from the flights on either side of it: the particle was well above it
    // between it and the neighbouring lowest points. Noise makes lowest points near an apex too, each
    // barely below its neighbours; those are dropped until every one left stands out.
    for (bool dropped = true; dropped;) {
      dropped = false;
      std::vector<size_t> kept;
      for (size_t m = 0; m < maxima.size(); ++m) {
        const size_t from = m > 0 ? maxima[m - 1] : 0, to = m + 1 < maxima.size() ? maxima[m + 1] : found.size() - 1;
        const double y = dets[found[maxima[m]]].y_px;
        double highest_before = y, highest_after = y;
        for (size_t j = from; j < maxima[m]; ++j) highest_before = std::min(highest_before, dets[found[j]].y_px);
        for (size_t j = maxima[m] + 1; j <= to; ++j) highest_after = std::min(highest_after, dets[found[j]].y_px);
        if (y - highest_before >= prominence_px || y - highest_after >= prominence_px)
          kept.push_back(maxima[m]);
        else
          dropped = true;
      }
      maxima = std::move(kept);
    }
    std::vector<size_t> out;  // indices into dets
    for (size_t m : maxima) out.push_back(found[m]);
    return merge_without_flight_between(out);
  }

  // Two lowest points with no clean free-flight frame between them are one contact (a resting or
  // rolling sphere, or truncated blobs at the plate).
  std::vector<size_t> merge_without_flight_between(const std::vector<size_t>& in) const {
    std::vector<size_t> out;
    for (size_t c : in) {
      if (!out.empty()) {
        bool flight = false;
        for (size_t i = out.back() + 1; i < c && !flight; ++i) flight = dets[i].usable();
        if (!flight) {
          if (dets[c].y_px > dets[out.back()].y_px) out.back() = c;
          continue;
        }
      }
      out.push_back(c);
    }
    return out;
  }
};

std::vector<Segment> segments_between(std::vector<Detection>& dets, const std::vector<size_t>& contacts) {
  std::vector<Segment> segments(contacts.size() + 1);
  size_t next_contact = 0;
  for (size_t i = 0; i < dets.size(); ++i) {
    while (next_contact < contacts.size() && i > contacts[next_contact]) ++next_contact;
    if (next_contact < contacts.size() && i == contacts[next_contact]) continue;  // the lowest frame itself
    if (dets[i].usable()) segments[next_contact].members.push_back(i);
  }
  return segments;
}

void fit_segments(std::vector<Segment>& segments, std::vector<Detection>& dets, const AnalysisOptions& options) {
  for (auto& seg : segments) {
    if (static_cast<int>(seg.members.size()) < options.min_fit_points) {
      seg.problem = "only " + std::to_string(seg.members.size()) + " clean frames (need " +
                    std::to_string(options.min_fit_points) + ")";
      continue;
    }
    std::vector<FitPoint> pts;
    for (size_t i : seg.members) pts.push_back({dets[i].t_s, dets[i].x_px, dets[i].y_px});
    std::vector<bool> inlier;
    seg.fit = fit_ballistic(pts, options.fixed_accel_px_s2, &inlier);
    if (!seg.fit) {
      seg.problem = "fit failed";
      continue;
    }
    std::vector<size_t> kept;
    for (size_t k = 0; k < seg.members.size(); ++k) {
      if (inlier[k])
        kept.push_back(seg.members[k]);
      else
        dets[seg.members[k]].flags |= kFitOutlier;
    }
    seg.members = kept;
  }
}

// dy/dt at a flight's end from its fit; nothing when it has too few frames for one (the contact is then
// a lowest point between higher ones, which is all its frames can tell).
std::optional<double> end_slope(const Segment& seg, bool at_end) {
  if (!seg.fit) return std::nullopt;
  return seg.fit->vy(at_end ? seg.fit->t_last : seg.fit->t_first);
}

// The flights' typical fit residual: the median of their rms, px (0 without fits).
double typical_rms(const std::vector<Segment>& segments) {
  std::vector<double> rms;
  for (const Segment& seg : segments)
    if (seg.fit) rms.push_back(seg.fit->rms_px);
  return median_of(rms).value_or(0.0);
}

// A contact is real only if the flight before it ends falling and the one after starts rising; a false
// one (noise at a low apex) is dropped and the flights around it merged, if they are one arc (one_arc):
// a flight whose few frames span unresolved bounces says nothing about its ends, and trusting it
// dropped the true contact beside it, then the next, down the whole track. `kept`: contacts already
// found to be real.
std::optional<size_t> first_false_contact(const std::vector<Segment>& segments, const std::vector<char>& kept) {
  for (size_t j = 0; j + 1 < segments.size(); ++j) {
    if (kept[j]) continue;
    const auto pre = end_slope(segments[j], true);
    const auto post = end_slope(segments[j + 1], false);
    if ((pre && *pre <= 0) || (post && *post >= 0)) return j;
  }
  return std::nullopt;
}

// Whether the flights on either side of contact j, with its lowest frame, are one ballistic arc: then
// the contact is noise at a low apex. When they are not (a reversal; or a flight whose few frames span
// unresolved bounces near the rest, whose end slope says nothing), the contact is real. Without this
// check one such flight at the end of a recording dropped its contact, and the merged flight the next,
// until no contact was left.
bool one_arc(const std::vector<Segment>& segments, size_t j, size_t contact, const std::vector<Detection>& dets,
             const AnalysisOptions& options) {
  std::vector<FitPoint> pts;
  for (size_t i : segments[j].members) pts.push_back({dets[i].t_s, dets[i].x_px, dets[i].y_px});
  pts.push_back({dets[contact].t_s, dets[contact].x_px, dets[contact].y_px});
  for (size_t i : segments[j + 1].members) pts.push_back({dets[i].t_s, dets[i].x_px, dets[i].y_px});
  std::vector<bool> inlier;
  const auto merged = fit_ballistic(pts, options.fixed_accel_px_s2, &inlier);
  if (!merged) return false;
  const auto kept = static_cast<size_t>(std::count(inlier.begin(), inlier.end(), true));
  // Against the flights' typical residuals (a poor flight beside it would excuse a poor merge, and the
  // merged flight the next).
  const double typical = std::max(0.5, typical_rms(segments));  // px: a floor for perfect fits
  return kept * 10 >= pts.size() * 9 && merged->rms_px <= 2 * typical;
}

std::vector<FitPoint> points_of(const std::vector<size_t>& members, const std::vector<Detection>& dets) {
  std::vector<FitPoint> pts;
  for (size_t i : members) pts.push_back({dets[i].t_s, dets[i].x_px, dets[i].y_px});
  return pts;
}

// Horizontal speed of a flight: least squares of x against t.
double horizontal_speed(const std::vector<FitPoint>& pts) {
  double st = 0, sx = 0, stt = 0, stx = 0;
  for (const auto& p : pts) st += p.t, sx += p.x, stt += p.t * p.t, stx += p.t * p.x;
  const double n = static_cast<double>(pts.size()), den = n * stt - st * st;
  return den > 0 ? (n * stx - st * sx) / den : 0.0;
}

// Few frames a flight: one acceleration for both flights of the bounce is all the frames can tell.
constexpr size_t kFramesForOwnAcceleration = 10;

std::optional<BounceFit> fit_with_lowest(std::vector<FitPoint>& before, std::vector<FitPoint>& after,
                                         const Detection& lowest, BounceAccel accel, double fixed) {
  std::optional<BounceFit> best = fit_bounce(before, after, accel, fixed);
  if (!lowest.usable() || !best) return best;
  // The lowest frame is on one side of the contact or the other (at a low frame rate it is seldom in
  // contact): it joins the side where it fits within three sigmas, the better one.
  const FitPoint p{lowest.t_s, lowest.x_px, lowest.y_px};
  const double allowed = best->sigma_px * best->sigma_px * (best->points - best->parameters) + 9 * best->sigma_px * best->sigma_px;
  std::optional<BounceFit> chosen;
  int side = -1;
  for (int s = 0; s < 2; ++s) {
    std::vector<FitPoint> b = before, a = after;
    (s == 0 ? b : a).push_back(p);
    std::sort(b.begin(), b.end(), [](auto& x, auto& y) { return x.t < y.t; });
    std::sort(a.begin(), a.end(), [](auto& x, auto& y) { return x.t < y.t; });
    auto f = fit_bounce(b, a, accel, fixed);
    if (!f) continue;
    const double ssr = f->sigma_px * f->sigma_px * (f->points - f->parameters);
    if (ssr <= allowed && (!chosen || f->sigma_px < chosen->sigma_px)) chosen = f, side = s;
  }
  if (!chosen) return best;
  (side == 0 ? before : after).push_back(p);
  return chosen;
}

// The row of the centre of a disc of radius r whose part above the line y = line (image y down; the
// detection region ends at the plate line) has its centroid at `centroid`: the visible part's centroid
// rises monotonically less than the centre as the disc goes below the line, so bisection inverts it.
double centre_of_cut_disc(double centroid, double r, double line) {
  auto visible_centroid = [&](double c) {
    const double h = line - c;  // the line's distance below the centre
    if (h >= r) return c;
    const double area = r * r * std::acos(-h / r) + h * std::sqrt(r * r - h * h);
    return c - 2.0 / 3 * std::pow(r * r - h * h, 1.5) / area;
  };
  double lo = centroid, hi = line + 0.99 * r;
  if (!(visible_centroid(hi) > centroid)) return std::nan("");
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (visible_centroid(mid) < centroid ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The largest approach of the centre beyond the touch row that a contact can have, as a fraction of the
// radius (see resolve_contact), and the farthest the flights' extrapolations can meet beyond it (they
// meet deeper than the centre goes: 12% of the radius for a 0.5 ms contact of a 1.2 mm bead at 0.94 m/s).
constexpr double kMostApproach = 0.15;
constexpr double kMostMeetingDepth = 0.25;
// The touch row's standard error, px: the plate line is a whole row (1/sqrt(12) of a pixel), the radius
// is the blob's, which the lighting biases by about a percent.
constexpr double kPlateRowStd = 0.29;
constexpr double kRadiusRelativeStd = 0.01;

// Where the bounce fit's flights cross the touch row y_touch (image y down): the falling flight at
// t_c + tau1 (tau1 <= 0), the rising one at t_c + tau2 (tau2 >= 0); nothing when one never reaches it.
struct TouchCrossings {
  double tau1 = 0, tau2 = 0;
  double v_touch = 0, v_separation = 0;  // the fits' speeds there
};

std::optional<TouchCrossings> touch_crossings(const BounceFit& fit, double y_touch) {
  auto crossing = [&](double v, double a, bool falling) -> std::optional<double> {
    // falling: y_c + v tau + a tau^2/2 = y_touch, tau < 0; rising: y_c - v tau + a tau^2/2 = y_touch, tau > 0.
    const double d = y_touch - fit.y_c, s = falling ? v : -v;
    if (std::abs(a) < 1e-12) {
      const double root = d / s;
      return (falling ? root <= 0 : root >= 0) ? std::optional<double>(root) : std::nullopt;
    }
    const double disc = s * s + 2 * a * d;
    if (disc < 0) return std::nullopt;
    // The root of the right sign nearest the meeting (none: the flight never reaches the row there).
    std::optional<double> best;
    for (const double root : {(-s + std::sqrt(disc)) / a, (-s - std::sqrt(disc)) / a})
      if ((falling ? root <= 0 : root >= 0) && (!best || std::abs(root) < std::abs(*best))) best = root;
    return best;
  };
  const auto tau1 = crossing(fit.v_in, fit.a_in, true), tau2 = crossing(fit.v_out, fit.a_out, false);
  if (!tau1 || !tau2) return std::nullopt;
  TouchCrossings c{*tau1, *tau2, fit.v_in + fit.a_in * *tau1, fit.v_out - fit.a_out * *tau2};
  if (!(c.v_touch > 0 && c.v_separation > 0)) return std::nullopt;
  return c;
}

// The speeds at the touch and at the separation, not where the flights' extrapolations meet (inside the
// contact, where gravity has added to the falling speed and taken from the rising one). Their errors are
// the fit's and the touch row's: moved by its standard error, the crossings move the speeds by a/v each.
void take_speeds_at_touch(BounceMeasurement& b, const BounceFit& fit, const TouchCrossings& c, double y_touch,
                          double y_touch_std) {
  b.v_impact_px_s = c.v_touch;
  b.v_rebound_px_s = c.v_separation;
  b.cor = c.v_separation / c.v_touch;
  // Central differences where both shifted rows are crossed, one-sided where only one is (a row moved
  // down past the flights' meeting is not crossed).
  auto lower = touch_crossings(fit, y_touch - y_touch_std), upper = touch_crossings(fit, y_touch + y_touch_std);
  double span = 2;
  if (!lower || !upper) {
    if (!lower && !upper) return;
    (lower ? upper : lower) = c;
    span = 1;
  }
  const double dv_in = std::abs(upper->v_touch - lower->v_touch) / span;
  const double dv_out = std::abs(upper->v_separation - lower->v_separation) / span;
  const double dcor = std::abs(upper->v_separation / upper->v_touch - lower->v_separation / lower->v_touch) / span;
  b.v_impact_std_px_s = std::hypot(b.v_impact_std_px_s, dv_in);
  b.v_rebound_std_px_s = std::hypot(b.v_rebound_std_px_s, dv_out);
  b.cor_std = std::hypot(b.cor_std, dcor);
}

// The fitted flight at time t: the falling one before the contact instant, the rising one after it.
double flight_row(const BounceFit& fit, double t) {
  return joined_flights_row(fit.t_c, fit.y_c, fit.v_in, fit.a_in, fit.v_out, fit.a_out, t);
}

// How far the frames between the crossings are from the flights' extrapolations, px: in a contact the
// plate decelerates the particle, so its centre is above (image y smaller than) them, by up to a third
// of their meeting depth near the middle (little near the touch and the separation), and never below
// them. When the touch row is wrong (too high: the edge of a plate seen by a rolled camera) and the
// contact instantaneous, the frames there are still on the flights.
struct OffTheFlights {
  double most_above = 0, most_below = 0, noise = 0;
  bool contact_seen() const { return most_above > 3 * noise && most_below < 3 * noise; }
};

OffTheFlights off_the_flights(const std::vector<std::pair<double, double>>& inside, const BounceFit& fit) {
  OffTheFlights off;
  off.noise = std::max(0.1, fit.sigma_px);  // px: a floor for perfect renders
  for (const auto& [t, c] : inside) {
    const double above = flight_row(fit, t) - c;
    off.most_above = std::max(off.most_above, above), off.most_below = std::max(off.most_below, -above);
  }
  return off;
}

// The contact phase, where the frames resolve it. The centre touches at y_touch = plate line - radius
// (the free flights' median diameter); the falling flight's fit reaches that row at t1, the rising one
// leaves it at t2: the duration is t2 - t1. The frames between show the centre below y_touch (their
// blobs are cut at the plate line: the centre is recovered from the cut disc's centroid): the deepest is
// the largest approach; the curvature of a parabola through the middle half of the contact is the peak
// deceleration (exact for a contact that is a parabola in time, 5-10% low for a half-sine). The speeds
// and the COR are then taken at t1 and t2. With fewer than five frames in the contact (a 1 ms contact at
// 2000 fps: two) the duration and the speeds at t1 and t2 are still measured when those frames are off
// the flights; the approach and the deceleration are not.
void resolve_contact(BounceMeasurement& b, const BounceFit& fit, const std::vector<Detection>& dets,
                     double last_before, double first_after, const AnalysisOptions& options,
                     std::optional<double> diameter_px, std::optional<double> seen_duration_s) {
  const std::string unresolved = "not resolved: ";
  if (!options.plate_y_px || !diameter_px) {
    b.contact_note = unresolved + "no plate line (the touch height needs it); the contact lasted less than contact_gap_s";
    return;
  }
  const double r = *diameter_px / 2, y_touch = *options.plate_y_px - r;
  const double y_touch_std = std::hypot(kPlateRowStd, kRadiusRelativeStd * r);
  const auto crossings = touch_crossings(fit, y_touch);
  const double depth = fit.y_c - y_touch;  // of the flights' meeting beyond the touch row
  // Once other bounces of the recording showed their contact (seen_duration_s: its median duration), this
  // one lasts too (the same particle and plate): the flights meeting beyond the touch row is then the
  // contact, however shallow (slow bounces), if it lasts about as long.
  const double least_depth = seen_duration_s ? 0.0 : 3 * std::hypot(fit.y_c_std, y_touch_std);
  if (!crossings || !(depth > least_depth)) {
    b.contact_note = unresolved + "the flights meet within the touch row's uncertainty; the contact lasted less than contact_gap_s";
    return;
  }
  const double t1 = fit.t_c + crossings->tau1, t2 = fit.t_c + crossings->tau2;
  std::vector<std::pair<double, double>> inside;  // (t, centre row) of the frames in contact
  for (const auto& d : dets)
    if (d.found && (d.flags & (kInconsistent | kUnreadable | kSecondParticle)) == 0 && d.t_s > std::max(t1, last_before) &&
        d.t_s < std::min(t2, first_after)) {
      const double c = centre_of_cut_disc(d.y_px, r, *options.plate_y_px);
      if (std::isfinite(c)) inside.emplace_back(d.t_s, c);
    }
  // A real contact compresses the particle and the plate by a few percent of its radius at most (a glass
  // bead by ~1%, a rubber ball at a few m/s by several): a centre reaching far beyond the touch row means
  // the line is not where the particle touches (the far edge of a plate seen from above, the edge of a
  // plate seen by a rolled camera), and the contact is not resolved from it.
  double deepest_centre = -1e300;
  for (const auto& [t, c] : inside) deepest_centre = std::max(deepest_centre, c - y_touch);
  if (deepest_centre > kMostApproach * r || depth > kMostMeetingDepth * r) {
    const std::string centre = inside.empty() ? "" : "the centre goes " + format_sig(deepest_centre, 3) + " px and ";
    b.contact_note = unresolved + centre + "the flights meet " +
                     format_sig(depth, 3) + " px beyond the plate line's touch row (a radius is " +
                     format_sig(r, 3) + " px): the line is not where the particle touches; the contact lasted "
                     "less than contact_gap_s";
    return;
  }
  const OffTheFlights off = off_the_flights(inside, fit);
  // A too-high touch row makes slow bounces "last" 2 x its error / v: far longer than a seen contact.
  const bool like_the_seen = seen_duration_s && off.most_below < 3 * off.noise &&
                             t2 - t1 > 0.5 * *seen_duration_s && t2 - t1 < 2 * *seen_duration_s;
  if (!off.contact_seen() && !like_the_seen) {
    b.contact_note = unresolved + std::to_string(inside.size()) +
                     " frames between the flights' crossings of the touch row, on the flights (no contact seen in "
                     "them); the contact lasted less than contact_gap_s";
    return;
  }
  b.contact_duration_s = t2 - t1;
  take_speeds_at_touch(b, fit, *crossings, y_touch, y_touch_std);
  if (inside.size() < 5) {
    b.contact_note = "resolved from the flights' crossings of the touch row: " + std::to_string(inside.size()) +
                     " frames in the contact (5 needed for the approach and the deceleration)";
    return;
  }
  b.max_approach_px = deepest_centre;
  // Curvature over the middle half: least squares of c = p0 + p1 u + p2 u^2, u = t - t_mid.
  const double t_mid = 0.5 * (t1 + t2), quarter = 0.25 * (t2 - t1);
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  int used = 0;
  for (const auto& [t, c] : inside) {
    if (std::abs(t - t_mid) > quarter) continue;
    const Eigen::Vector3d x(1, t - t_mid, (t - t_mid) * (t - t_mid));
    normal += x * x.transpose(), rhs += c * x, ++used;
  }
  if (used >= 5) b.peak_decel_px_s2 = -2 * normal.ldlt().solve(rhs)[2];  // image y down: a maximum of y
  b.contact_note = "resolved: " + std::to_string(inside.size()) + " frames in the contact";
}

BounceMeasurement measure_contact(const Segment& pre_seg, const Segment& post_seg, const std::vector<Detection>& dets,
                                  size_t lowest_index, const AnalysisOptions& options, std::optional<double> diameter_px,
                                  std::optional<double> seen_duration_s) {
  const Detection& lowest = dets[lowest_index];
  BounceMeasurement b;
  b.t_impact_s = lowest.t_s;
  std::vector<FitPoint> before = points_of(pre_seg.members, dets), after = points_of(post_seg.members, dets);
  const BounceAccel accel = options.fixed_accel_px_s2 ? BounceAccel::fixed
                            : std::min(before.size(), after.size()) < kFramesForOwnAcceleration ? BounceAccel::shared
                                                                                                  : BounceAccel::separate;
  const std::optional<BounceFit> fit =
      fit_with_lowest(before, after, lowest, accel, options.fixed_accel_px_s2.value_or(0.0));
  b.frames_before = static_cast<int>(before.size());
  b.frames_after = static_cast<int>(after.size());
  if (!fit) {
    if (before.size() < 2) add_flag(b.flags, "no_fit_before: " + std::to_string(before.size()) + " clean frames");
    if (after.size() < 2) add_flag(b.flags, "no_fit_after: " + std::to_string(after.size()) + " clean frames");
    if (before.size() >= 2 && after.size() >= 2)
      add_flag(b.flags, "too_few_frames: " + std::to_string(before.size() + after.size()) + " around the contact");
    b.contact_note = "no bounce fit";
    return b;
  }
  b.fitted = true;
  b.t_impact_s = fit->t_c;
  // The fit joins the flights at one instant: it resolves no contact phase, only bounds it by the
  // frames on either side.
  double last_before = -1e300, first_after = 1e300;
  for (const auto& p : before) last_before = std::max(last_before, p.t);
  for (const auto& p : after) first_after = std::min(first_after, p.t);
  b.contact_gap_s = first_after - last_before;
  b.contact_note = "not resolved: the flights are fitted as meeting at one instant; the contact lasted less than contact_gap_s";
  b.v_impact_px_s = b.fit_v_in_px_s = fit->v_in;
  b.v_rebound_px_s = b.fit_v_out_px_s = fit->v_out;
  b.v_impact_std_px_s = fit->v_in_std;
  b.v_rebound_std_px_s = fit->v_out_std;
  b.vx_impact_px_s = horizontal_speed(before);
  b.vx_rebound_px_s = horizontal_speed(after);
  b.contact_y_px = fit->y_c;
  b.contact_y_std_px = fit->y_c_std;
  b.accel_px_s2 = fit->a_in;
  b.accel_std_px_s2 = fit->a_in_std;
  b.accel_after_px_s2 = fit->a_out;
  b.accel_shared = accel == BounceAccel::shared;
  b.fit_sigma_px = fit->sigma_px;
  if (!(fit->v_in > 0 && fit->v_out > 0)) {
    add_flag(b.flags, "not_a_bounce");
    return b;
  }
  b.cor = fit->cor;
  b.cor_std = fit->cor_std;
  b.measured = true;
  resolve_contact(b, *fit, dets, last_before, first_after, options, diameter_px, seen_duration_s);
  if (b.accel_shared) add_flag(b.flags, "few_frames_shared_accel");
  if (fit->misfit_factor > 1.5) add_flag(b.flags, "correlated_residuals_errors_x" + format_sig(fit->misfit_factor, 2));
  if (options.plate_y_px && fit->y_c > *options.plate_y_px + 1) add_flag(b.flags, "contact_below_plate_line");
  return b;
}
}  // namespace

namespace {
// The particle falls less than a pixel in the first milliseconds after its release, so the frames that
// stay put run past it. The first flight starts from rest: its fit's vertex (dy/dt = 0) is the release.
// Frames held after it are in flight.
void refine_release(std::vector<Detection>& dets, TrajectoryAnalysis& result) {
  if (!result.release_frame || result.bounces.empty() || !result.bounces.front().fitted) return;
  const BounceMeasurement& first = result.bounces.front();
  if (first.segment_before != 0 || !(first.accel_px_s2 > 0)) return;
  const double t_vertex = first.t_impact_s - first.fit_v_in_px_s / first.accel_px_s2;
  double t_first_held = 1e300, t_last_held = -1e300;
  for (const auto& d : dets)
    if (d.phase == Phase::held) t_first_held = std::min(t_first_held, d.t_s), t_last_held = std::max(t_last_held, d.t_s);
  if (!(t_vertex > t_first_held && t_vertex < t_last_held)) return;
  result.release_t_s = t_vertex;
  for (auto& d : dets)
    if (d.phase == Phase::held && d.t_s > t_vertex) d.phase = Phase::flight;
  for (const auto& d : dets)
    if (d.phase == Phase::held) result.release_frame = d.frame;
}

// A bounce fit whose residuals are far above the others' joins flights that are not two ballistic arcs
// around one contact (missed contacts of tiny bounces, a rolling particle): it measures nothing.
void reject_poor_fits(std::vector<BounceMeasurement>& bounces) {
  std::vector<double> sigmas;
  for (const auto& b : bounces)
    if (b.measured) sigmas.push_back(b.fit_sigma_px);
  if (sigmas.size() < 3) return;
  const double typical = *median_of(sigmas);
  for (auto& b : bounces)
    if (b.measured && b.fit_sigma_px > std::max(4 * typical, 0.5)) {
      b.measured = false;
      add_flag(b.flags, "poor_fit: residuals " + format_sig(b.fit_sigma_px, 2) + " px against " +
                            format_sig(typical, 2) + " px for the others (missed contacts or not ballistic)");
    }
}

// A passive sphere dropped on a plate cannot rebound faster than it came in: a COR beyond 1 by more than
// three of its standard deviations is a misplaced contact (a shadow merged with the particle near the
// plate, missed frames), not a measurement.
void reject_impossible_cors(std::vector<BounceMeasurement>& bounces) {
  for (auto& b : bounces)
    if (b.measured && b.cor > 1 + 3 * b.cor_std) {
      b.measured = false;
      add_flag(b.flags, "cor_above_one: " + format_sig(b.cor, 4) + " +- " + format_sig(b.cor_std, 2) +
                            " (the contact is misplaced: a shadow merged with the particle, or missed frames)");
    }
}
}  // namespace

double BounceMeasurement::fitted_y(double t) const {
  return joined_flights_row(t_impact_s, contact_y_px, fit_v_in_px_s, accel_px_s2, fit_v_out_px_s, accel_after_px_s2, t);
}

namespace {
// The size change that counts as perspective, from bench/tracker/robustness_sweep.py's renders (see
// docs/tracker_robustness.md): perspective gave 9.1% (t = 300) and 13.3% (t = 50) there, 12.3% (t = 10.7)
// on RedBall.mp4; without it, an 8 px ball's noisy diameters gave 9.7% (t = 5.2), uncorrected lens
// distortion with front light 5.1% (t = 8.7), a 120 px ball cut by the plate 4.2% (t = 7.1). So: a change
// of at least 8% whose largest slope stands out by 8 standard errors.
constexpr double kPerspectiveChange = 0.08;
constexpr double kPerspectiveT = 8.0;

// Fits the diameter model to the free flights' detections and, when the size changes measurably, scales
// every found detection's position about the principal point (perspective_scale records the factor).
PerspectiveCorrection correct_perspective(std::vector<Detection>& dets, const cv::Point2d& principal) {
  PerspectiveCorrection pc;
  pc.principal_point_px = principal;
  std::vector<size_t> used;
  for (size_t i = 0; i < dets.size(); ++i)
    if (dets[i].usable() && dets[i].phase == Phase::flight && dets[i].diameter_px > 0) used.push_back(i);
  if (used.size() < 12) return pc;
  double t0 = 0, x0 = 0, y0 = 0;
  for (size_t i : used) t0 += dets[i].t_s, x0 += dets[i].x_px, y0 += dets[i].y_px;
  const double n = static_cast<double>(used.size());
  pc.t0_s = t0 / n, pc.x0_px = x0 / n, pc.y0_px = y0 / n;
  auto row = [&](const Detection& d) {
    return Eigen::Vector4d(1, d.t_s - pc.t0_s, (d.x_px - pc.x0_px) / 1000, (d.y_px - pc.y0_px) / 1000);
  };
  // Least squares twice: all points, then those within four robust sigmas of the first fit (a blob merged
  // with its shadow or cut by the plate for a frame).
  std::vector<bool> keep(used.size(), true);
  Eigen::Vector4d c = Eigen::Vector4d::Zero();
  Eigen::Matrix4d normal;
  double sigma = 0;
  int kept = 0;
  for (int pass = 0; pass < 2; ++pass) {
    normal.setZero();
    Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
    kept = 0;
    for (size_t k = 0; k < used.size(); ++k)
      if (keep[k]) {
        const Eigen::Vector4d x = row(dets[used[k]]);
        normal += x * x.transpose(), rhs += x / dets[used[k]].diameter_px, ++kept;
      }
    if (kept < 12) return pc;
    c = normal.completeOrthogonalDecomposition().solve(rhs);
    std::vector<double> residuals;
    for (size_t k = 0; k < used.size(); ++k) residuals.push_back(std::abs(1 / dets[used[k]].diameter_px - row(dets[used[k]]).dot(c)));
    const double mad = 1.4826 * *median_of(residuals);
    if (pass == 0)
      for (size_t k = 0; k < used.size(); ++k) keep[k] = residuals[k] <= 4 * mad;
    double ss = 0;
    for (size_t k = 0; k < used.size(); ++k)
      if (keep[k]) ss += residuals[k] * residuals[k];
    sigma = std::sqrt(ss / std::max(1, kept - 4));
  }
  const Eigen::Matrix4d cov = sigma * sigma * normal.completeOrthogonalDecomposition().pseudoInverse();
  double lo = 1e300, hi = -1e300, t_max = 0;
  for (size_t i : used) {
    const double v = row(dets[i]).dot(c);
    lo = std::min(lo, v), hi = std::max(hi, v);
  }
  for (int j = 1; j < 4; ++j)
    if (cov(j, j) > 0) t_max = std::max(t_max, std::abs(c[j]) / std::sqrt(cov(j, j)));
  std::vector<double> diameters;
  for (size_t i : used) diameters.push_back(dets[i].diameter_px);
  pc.reference_diameter_px = *median_of(diameters);
  pc.size_change = lo > 0 ? (hi - lo) / (0.5 * (hi + lo)) : 0.0;
  pc.size_change_t = t_max;
  for (int j = 0; j < 4; ++j) pc.coef[j] = c[j];
  if (!(lo > 0) || pc.size_change < kPerspectiveChange || t_max < kPerspectiveT) return pc;
  pc.applied = true;
  for (auto& d : dets) {
    if (!d.found) continue;
    const double s = pc.scale_at(d.t_s, d.x_px, d.y_px);
    d.perspective_scale = s;
    d.x_px = principal.x + (d.x_px - principal.x) * s;
    d.y_px = principal.y + (d.y_px - principal.y) * s;
  }
  return pc;
}
}  // namespace

double PerspectiveCorrection::scale_at(double t, double x, double y) const {
  if (!applied) return 1.0;
  const double inverse = coef[0] + coef[1] * (t - t0_s) + coef[2] * (x - x0_px) / 1000 + coef[3] * (y - y0_px) / 1000;
  return inverse > 0 ? reference_diameter_px * inverse : 1.0;
}

TrajectoryAnalysis analyse_trajectory(std::vector<Detection>& dets, const AnalysisOptions& given) {
  TrajectoryAnalysis result;
  AnalysisOptions options = given;
  const MotionSpan span = classify_motion(dets);
  if (options.principal_point_px) {
    result.perspective = correct_perspective(dets, *options.principal_point_px);
    if (result.perspective.applied) {
      // The plate line is an image row; the corrected positions are not in image rows.
      options.plate_y_px.reset();
      result.warnings.push_back(
          "the particle's image size changes by " + format_sig(100 * result.perspective.size_change, 2) +
          "% along its track (perspective: it moves in depth, or the camera looks down on it): positions are "
          "scaled by the size, to the pixel scale of a " + format_sig(result.perspective.reference_diameter_px, 4) +
          " px particle (perspective_scale in trajectory.csv); a motion in depth still biases the COR by an "
          "amount the frames cannot tell without the camera's focal length");
    }
  }
  if (span.release) result.release_frame = dets[*span.release].frame;
  if (span.rest_start) result.rest_frame = dets[*span.rest_start].frame;
  if (span.end) result.end_frame = dets[*span.end].frame;
  std::vector<double> diameters;
  for (const auto& d : dets)
    if (d.usable()) diameters.push_back(d.diameter_px);
  result.diameter_px = median_of(diameters);
  if (!result.diameter_px) result.diameter_px = span.diameter_px;
  ContactFinder finder{dets, {}, std::max(2.0, 0.1 * result.diameter_px.value_or(20.0))};
  for (size_t i = 0; i < dets.size(); ++i)
    if (ContactFinder::in_motion(dets[i])) finder.found.push_back(i);
  std::vector<size_t> contacts = finder.candidates();

  std::vector<char> real(contacts.size(), 0);
  while (true) {
    for (auto& d : dets) d.flags &= ~(kFitOutlier | kInContact);
    result.segments = segments_between(dets, contacts);
    fit_segments(result.segments, dets, options);
    auto false_contact = first_false_contact(result.segments, real);
    if (!false_contact) break;
    if (!one_arc(result.segments, *false_contact, contacts[*false_contact], dets, options)) {
      real[*false_contact] = 1;
      continue;
    }
    contacts.erase(contacts.begin() + static_cast<long>(*false_contact));
    real.erase(real.begin() + static_cast<long>(*false_contact));
  }
  for (size_t c : contacts) dets[c].flags |= kInContact, dets[c].phase = Phase::contact;
  for (auto& d : dets)
    if (d.found && (d.flags & kTouchesPlate) && d.phase == Phase::flight) d.flags |= kInContact, d.phase = Phase::contact;

  auto measure = [&](size_t j, std::optional<double> seen_duration_s) {
    BounceMeasurement b = measure_contact(result.segments[j], result.segments[j + 1], dets, contacts[j], options,
                                          result.diameter_px, seen_duration_s);
    b.index = static_cast<int>(j + 1);
    b.segment_before = static_cast<int>(j);
    b.segment_after = static_cast<int>(j + 1);
    return b;
  };
  for (size_t j = 0; j < contacts.size(); ++j) result.bounces.push_back(measure(j, std::nullopt));
  reject_poor_fits(result.bounces);
  reject_impossible_cors(result.bounces);
  // Contacts seen in their own frames (first pass), among the bounces kept: the others are measured again
  // knowing the contact lasts.
  std::vector<double> seen;
  for (const auto& b : result.bounces)
    if (b.measured && std::isfinite(b.contact_duration_s)) seen.push_back(b.contact_duration_s);
  if (!seen.empty()) {
    const double typical = *median_of(seen);
    for (size_t j = 0; j < contacts.size(); ++j)
      if (result.bounces[j].measured && !std::isfinite(result.bounces[j].contact_duration_s))
        result.bounces[j] = measure(j, typical);
    reject_poor_fits(result.bounces);
    reject_impossible_cors(result.bounces);
  }
  for (const auto& b : result.bounces)
    if (b.measured && !result.contact_y_px) result.contact_y_px = b.contact_y_px;
  refine_release(dets, result);
  for (size_t s = 0; s < result.segments.size(); ++s) {
    const auto& fit = result.segments[s].fit;
    if (fit && fit->rms_px > std::max(1.0, 0.02 * result.diameter_px.value_or(0.0)))
      result.warnings.push_back("flight " + std::to_string(s + 1) + " fits poorly (rms " + format_sig(fit->rms_px, 3) +
                                " px): a contact may be missed inside it");
  }
  return result;
}

std::vector<BounceMeasurement> finite_difference_bounces(const std::vector<Detection>& detections,
                                                         const AnalysisOptions&) {
  std::vector<Detection> dets = detections;
  const MotionSpan span = classify_motion(dets);
  ContactFinder finder{dets, {}, std::max(2.0, 0.1 * span.diameter_px.value_or(20.0))};
  for (size_t i = 0; i < dets.size(); ++i)
    if (ContactFinder::in_motion(dets[i])) finder.found.push_back(i);
  std::vector<BounceMeasurement> out;
  for (size_t c : finder.candidates()) {
    auto k = std::find(finder.found.begin(), finder.found.end(), c) - finder.found.begin();
    const Detection& before = dets[finder.found[k - 1]];
    const Detection& lowest = dets[c];
    const Detection& after = dets[finder.found[k + 1]];
    BounceMeasurement b;
    b.index = static_cast<int>(out.size() + 1);
    b.t_impact_s = lowest.t_s;
    b.v_impact_px_s = (lowest.y_px - before.y_px) / (lowest.t_s - before.t_s);
    b.v_rebound_px_s = (lowest.y_px - after.y_px) / (after.t_s - lowest.t_s);
    b.vx_impact_px_s = (lowest.x_px - before.x_px) / (lowest.t_s - before.t_s);
    b.vx_rebound_px_s = (after.x_px - lowest.x_px) / (after.t_s - lowest.t_s);
    b.frames_before = b.frames_after = 1;
    b.measured = b.v_impact_px_s > 0 && b.v_rebound_px_s > 0;
    if (b.measured)
      b.cor = b.v_rebound_px_s / b.v_impact_px_s;
    else
      add_flag(b.flags, "not_a_bounce");
    b.cor_std = std::nan("");
    b.contact_gap_s = after.t_s - before.t_s;
    b.contact_note = "not resolved: finite differences across the lowest frame (thesis mode)";
    out.push_back(b);
  }
  return out;
}

}  // namespace cor::tracker

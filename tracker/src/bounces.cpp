#include "cor/tracker/bounces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cor::tracker {

namespace {
std::optional<double> median(std::vector<double> values) {
  if (values.empty()) return std::nullopt;
  auto mid = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

void add_flag(std::string& flags, const std::string& flag) {
  if (!flags.empty()) flags += '|';
  flags += flag;
}

struct ContactFinder {
  const std::vector<Detection>& dets;
  std::vector<size_t> found;  // detections with a particle, in frame order
  double y_ref;               // centre row at contact (or the lowest seen)
  double near_px;             // a lowest point this close to y_ref can be a contact

  // Local maxima of image y (lowest points): impossible in free flight, where y is convex in time.
  std::vector<size_t> candidates() const {
    std::vector<size_t> out;  // indices into dets
    for (size_t k = 1; k + 1 < found.size(); ++k) {
      double y = dets[found[k]].y_px, prev = dets[found[k - 1]].y_px, next = dets[found[k + 1]].y_px;
      if (y >= prev && y > next && y >= y_ref - near_px) out.push_back(found[k]);
    }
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

// A contact is real only if the flight before it ends falling and the one after starts rising; a false
// one (noise at a low apex) is dropped and the flights around it merged.
std::optional<size_t> first_false_contact(const std::vector<Segment>& segments) {
  for (size_t j = 0; j + 1 < segments.size(); ++j) {
    const auto& pre = segments[j].fit;
    const auto& post = segments[j + 1].fit;
    if ((pre && pre->vy(pre->t_last) <= 0) || (post && post->vy(post->t_first) >= 0)) return j;
  }
  return std::nullopt;
}

BounceMeasurement measure_contact(const Segment& pre_seg, const Segment& post_seg, const Detection& lowest,
                                  const std::optional<double>& contact_y, double frame_interval) {
  BounceMeasurement b;
  b.t_impact_s = lowest.t_s;
  b.frames_before = static_cast<int>(pre_seg.members.size());
  b.frames_after = static_cast<int>(post_seg.members.size());
  if (!pre_seg.fit) add_flag(b.flags, "no_fit_before: " + pre_seg.problem);
  if (!post_seg.fit) add_flag(b.flags, "no_fit_after: " + post_seg.problem);
  if (!pre_seg.fit || !post_seg.fit) return b;
  const BallisticFit& pre = *pre_seg.fit;
  const BallisticFit& post = *post_seg.fit;

  std::optional<SpeedAt> in, out;
  if (contact_y) {
    in = pre.at_level(*contact_y, true);
    out = post.at_level(*contact_y, false);
  }
  if (!in || !out) {
    auto t_meet = meeting_time(pre, post);
    if (!t_meet) {
      add_flag(b.flags, "fits_do_not_meet");
      return b;
    }
    in = pre.at_time(*t_meet);
    out = post.at_time(*t_meet);
    if (contact_y) add_flag(b.flags, "contact_from_meeting");
  }
  b.t_impact_s = in->t;
  b.contact_duration_s = out->t - in->t;
  b.v_impact_px_s = in->v;
  b.v_rebound_px_s = -out->v;
  b.v_impact_std_px_s = in->v_std;
  b.v_rebound_std_px_s = out->v_std;
  b.vx_impact_px_s = pre.vx;
  b.vx_rebound_px_s = post.vx;
  if (!(b.v_impact_px_s > 0 && b.v_rebound_px_s > 0)) {
    add_flag(b.flags, "not_a_bounce");
    return b;
  }
  b.cor = b.v_rebound_px_s / b.v_impact_px_s;
  b.cor_std = b.cor * std::hypot(b.v_impact_std_px_s / b.v_impact_px_s, b.v_rebound_std_px_s / b.v_rebound_px_s);
  b.measured = true;
  if (in->t < pre.t_last - frame_interval || out->t > post.t_first + frame_interval)
    add_flag(b.flags, "contact_outside_gap");
  if (std::abs(b.contact_duration_s) > 2 * frame_interval) add_flag(b.flags, "long_contact");
  return b;
}

ContactFinder make_finder(const std::vector<Detection>& dets, const AnalysisOptions& options,
                          std::optional<double> diameter, std::optional<double>& contact_y) {
  ContactFinder finder{dets, {}, 0, 0};
  double lowest = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < dets.size(); ++i)
    if (dets[i].found) finder.found.push_back(i), lowest = std::max(lowest, dets[i].y_px);
  const double d = diameter.value_or(20.0);
  if (options.plate_y_px && diameter) contact_y = *options.plate_y_px - d / 2;
  finder.y_ref = contact_y.value_or(lowest);
  finder.near_px = d;
  return finder;
}
}  // namespace

TrajectoryAnalysis analyse_trajectory(std::vector<Detection>& dets, const AnalysisOptions& options) {
  TrajectoryAnalysis result;
  std::vector<double> diameters;
  for (const auto& d : dets)
    if (d.usable()) diameters.push_back(d.diameter_px);
  result.diameter_px = median(diameters);
  ContactFinder finder = make_finder(dets, options, result.diameter_px, result.contact_y_px);
  std::vector<size_t> contacts = finder.candidates();

  while (true) {
    for (auto& d : dets) d.flags &= ~(kFitOutlier | kInContact);
    result.segments = segments_between(dets, contacts);
    fit_segments(result.segments, dets, options);
    auto false_contact = first_false_contact(result.segments);
    if (!false_contact) break;
    contacts.erase(contacts.begin() + static_cast<long>(*false_contact));
  }
  for (size_t c : contacts) dets[c].flags |= kInContact;
  for (auto& d : dets)
    if (d.found && (d.flags & kTouchesPlate)) d.flags |= kInContact;

  const double frame_interval = dets.size() > 1 ? (dets.back().t_s - dets.front().t_s) /
                                                      std::max<double>(1, dets.back().frame - dets.front().frame)
                                                : 0.0;
  for (size_t j = 0; j < contacts.size(); ++j) {
    BounceMeasurement b = measure_contact(result.segments[j], result.segments[j + 1], dets[contacts[j]],
                                          result.contact_y_px, frame_interval);
    b.index = static_cast<int>(j + 1);
    b.segment_before = static_cast<int>(j);
    b.segment_after = static_cast<int>(j + 1);
    result.bounces.push_back(b);
  }
  for (size_t s = 0; s < result.segments.size(); ++s) {
    const auto& fit = result.segments[s].fit;
    if (fit && fit->rms_px > 1.0)
      result.warnings.push_back("flight " + std::to_string(s + 1) + " fits poorly (rms " +
                                std::to_string(fit->rms_px) + " px): a contact may be missed inside it");
  }
  return result;
}

std::vector<BounceMeasurement> finite_difference_bounces(const std::vector<Detection>& dets,
                                                         const AnalysisOptions& options) {
  std::vector<double> diameters;
  for (const auto& d : dets)
    if (d.found) diameters.push_back(d.diameter_px);
  std::optional<double> contact_y;
  ContactFinder finder = make_finder(dets, options, median(diameters), contact_y);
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
    out.push_back(b);
  }
  return out;
}

}  // namespace cor::tracker

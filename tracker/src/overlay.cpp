// The contact sheet of `cor track --overlay`: frames around each bounce with what was tracked drawn on
// them, so that a user sees (as in Tracker) that the blob was the particle and where the contact was.
#include <opencv2/imgproc.hpp>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/png.hpp"
#include "cor/tracker/track.hpp"
#include "frame_range.hpp"

namespace cor::tracker {
namespace {

constexpr int kTile = 200;             // pixels of a tile on the sheet
constexpr int kFramesEachSide = 2;     // frames before and after the one nearest the contact

cv::Mat as_bgr8(const cv::Mat& native, double full_scale) {
  cv::Mat out;
  if (native.depth() == CV_16U)
    native.convertTo(out, CV_8U, 255.0 / full_scale);
  else
    out = native;
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  if (out.channels() == 4) cv::cvtColor(out, out, cv::COLOR_BGRA2BGR);
  return out;
}

// Index of the detection nearest in time to t.
size_t nearest_frame(const std::vector<Detection>& dets, double t) {
  size_t best = 0;
  for (size_t i = 1; i < dets.size(); ++i)
    if (std::abs(dets[i].t_s - t) < std::abs(dets[best].t_s - t)) best = i;
  return best;
}

// Where a tracked position (scaled by the perspective correction, bounces.hpp) is in the image.
cv::Point2d in_image(const PerspectiveCorrection& pc, cv::Point2d p, double scale) {
  if (!pc.applied || !(scale > 0)) return p;
  return pc.principal_point_px + (p - pc.principal_point_px) * (1 / scale);
}

// A tile: the frame around `centre` (a square of `side` pixels), scaled to kTile, with the detection's
// outline (a circle of its measured diameter) and centre, and the fitted contact point.
cv::Mat tile(const cv::Mat& frame, cv::Point2d centre, double side, const Detection& d, cv::Point2d contact,
             const std::string& caption, const PerspectiveCorrection& pc) {
  const cv::Rect wanted(static_cast<int>(centre.x - side / 2), static_cast<int>(centre.y - side / 2),
                        static_cast<int>(side), static_cast<int>(side));
  cv::Mat crop(wanted.size(), CV_8UC3, cv::Scalar(40, 40, 40));
  const cv::Rect inside = wanted & cv::Rect(0, 0, frame.cols, frame.rows);
  if (inside.area() > 0) frame(inside).copyTo(crop(inside - wanted.tl()));
  cv::Mat out;
  const double zoom = kTile / side;
  cv::resize(crop, out, cv::Size(kTile, kTile), 0, 0, zoom > 1 ? cv::INTER_NEAREST : cv::INTER_AREA);
  auto to_tile = [&](cv::Point2d p) {
    return cv::Point(static_cast<int>((p.x - wanted.x) * zoom), static_cast<int>((p.y - wanted.y) * zoom));
  };
  if (d.found) {
    const cv::Scalar colour = d.usable() ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 165, 255);
    const cv::Point2d at = in_image(pc, {d.x_px, d.y_px}, d.perspective_scale);
    cv::circle(out, to_tile(at), std::max(2, static_cast<int>(d.diameter_px / 2 * zoom)), colour, 1, cv::LINE_AA);
    cv::drawMarker(out, to_tile(at), colour, cv::MARKER_CROSS, 10, 1);
  }
  cv::drawMarker(out, to_tile(contact), cv::Scalar(0, 0, 255), cv::MARKER_TILTED_CROSS, 12, 2);
  cv::putText(out, caption, {4, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return out;
}
}  // namespace

void write_overlay(const FrameSource& stored, const TrackResult& r, const std::filesystem::path& file) {
  // The positions are in the frames as tracked: turned when the fall was not down the stored frames.
  const int turns = r.settings.value("quarter_turns_cw", 0);
  const std::unique_ptr<FrameSource> turned = turns ? turned_frames(stored, nullptr, turns) : nullptr;
  const FrameSource& source = turned ? *turned : stored;
  const double diameter = r.analysis.diameter_px.value_or(20.0);
  const double side = std::max(40.0, 5 * diameter);
  std::vector<cv::Mat> rows;
  for (const auto& b : r.analysis.bounces) {
    if (!b.fitted || r.detections.empty()) continue;
    const size_t centre_index = nearest_frame(r.detections, b.t_impact_s);
    double x_contact = r.detections[centre_index].x_px;
    if (r.detections[centre_index].found == false)
      for (const auto& d : r.detections)
        if (d.found && std::abs(d.t_s - b.t_impact_s) < std::abs(r.detections[centre_index].t_s - b.t_impact_s) + 1e-12)
          x_contact = d.x_px;
    // The fitted contact is in the corrected positions; the perspective's scale is a function of the image
    // position, found by a few fixed-point steps.
    const cv::Point2d fitted(x_contact + b.vx_impact_px_s * (b.t_impact_s - r.detections[centre_index].t_s),
                             b.contact_y_px);
    cv::Point2d contact = fitted;
    for (int step = 0; step < 8; ++step)
      contact = in_image(r.analysis.perspective, fitted,
                         r.analysis.perspective.scale_at(b.t_impact_s, contact.x, contact.y));
    std::vector<cv::Mat> tiles;
    for (long k = -kFramesEachSide; k <= kFramesEachSide; ++k) {
      const long i = static_cast<long>(centre_index) + k;
      if (i < 0 || i >= static_cast<long>(r.detections.size())) {
        tiles.push_back(cv::Mat(kTile, kTile, CV_8UC3, cv::Scalar(255, 255, 255)));
        continue;
      }
      const Detection& d = r.detections[static_cast<size_t>(i)];
      cv::Mat frame;
      try {
        frame = as_bgr8(source.read_native(static_cast<size_t>(i)), source.full_scale());
      } catch (const Error&) {
        frame = cv::Mat(source.read(0).size(), CV_8UC3, cv::Scalar(0, 0, 0));
      }
      const std::string caption = "bounce " + std::to_string(b.index) + "  frame " + std::to_string(d.frame) + " " +
                                  phase_name(d.phase);
      tiles.push_back(tile(frame, contact, side, d, contact, caption, r.analysis.perspective));
    }
    cv::Mat row;
    cv::hconcat(tiles, row);
    rows.push_back(row);
  }
  if (rows.empty()) return;
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  write_file_atomic(file, encode_png(sheet));
}

}  // namespace cor::tracker

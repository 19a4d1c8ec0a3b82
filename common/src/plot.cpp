#include "cor/common/plot.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/png.hpp"
#include "cor/common/strings.hpp"

namespace cor {

Rgb palette(size_t index) {
  static constexpr Rgb colours[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                                    {148, 103, 189}, {140, 86, 75},  {227, 119, 194}, {127, 127, 127},
                                    {188, 189, 34},  {23, 190, 207}};
  return colours[index % std::size(colours)];
}

Plot::Plot(std::string title, std::string x_label, std::string y_label)
    : title_(std::move(title)), x_label_(std::move(x_label)), y_label_(std::move(y_label)) {}

Plot& Plot::line(const std::vector<double>& x, const std::vector<double>& y, Rgb colour, std::string label,
                 int thickness, bool dashed) {
  series_.push_back({x, y, {}, colour, std::move(label), true, thickness, dashed});
  return *this;
}

Plot& Plot::points(const std::vector<double>& x, const std::vector<double>& y, Rgb colour, std::string label,
                   const std::vector<double>& y_error, int radius) {
  series_.push_back({x, y, y_error, colour, std::move(label), false, radius, false});
  return *this;
}

Plot& Plot::vertical_line(double x, Rgb colour, bool) {
  vlines_.push_back({x, colour});
  return *this;
}
Plot& Plot::horizontal_line(double y, Rgb colour, bool) {
  hlines_.push_back({y, colour});
  return *this;
}
Plot& Plot::x_range(double lo, double hi) {
  x_range_ = {lo, hi};
  return *this;
}
Plot& Plot::y_range(double lo, double hi) {
  y_range_ = {lo, hi};
  return *this;
}

namespace {
cv::Scalar bgr(Rgb c) { return cv::Scalar(c.b, c.g, c.r); }

double nice_step(double span, int target_ticks) {
  double raw = span / std::max(1, target_ticks);
  double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * magnitude >= raw) return m * magnitude;
  return 10 * magnitude;
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void include(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  void finish() {
    if (!std::isfinite(lo)) lo = 0, hi = 1;
    if (hi - lo < 1e-12 * std::max(1.0, std::abs(hi))) {
      lo -= 0.5;
      hi += 0.5;
    } else {
      double pad = 0.04 * (hi - lo);
      lo -= pad;
      hi += pad;
    }
  }
};

void dashed_line(cv::Mat& img, cv::Point a, cv::Point b, cv::Scalar colour, int thickness) {
  double length = std::hypot(b.x - a.x, b.y - a.y);
  int dashes = std::max(1, static_cast<int>(length / 8));
  for (int i = 0; i < dashes; i += 2) {
    double t0 = static_cast<double>(i) / dashes, t1 = static_cast<double>(i + 1) / dashes;
    cv::line(img, a + (b - a) * t0, a + (b - a) * t1, colour, thickness, cv::LINE_AA);
  }
}
}  // namespace

void Plot::save_png(const std::filesystem::path& path, int width, int height) const {
  write_file_atomic(path, encode_png(render(width, height)));
}

Plot& Plot::text(double x, double y, std::string label, Rgb colour) {
  texts_.push_back({x, y, std::move(label), colour});
  return *this;
}

cv::Mat Plot::render(int width, int height) const {
  Range xr, yr;
  for (const auto& s : series_) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xr.include(s.x[i]);
      double err = i < s.y_error.size() && std::isfinite(s.y_error[i]) ? s.y_error[i] : 0.0;
      yr.include(s.y[i] - err);
      yr.include(s.y[i] + err);
    }
  }
  for (auto& [x, c] : vlines_) xr.include(x);
  for (auto& [y, c] : hlines_) yr.include(y);
  xr.finish();
  yr.finish();
  if (x_range_) xr.lo = x_range_->first, xr.hi = x_range_->second;
  if (y_range_) yr.lo = y_range_->first, yr.hi = y_range_->second;

  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 95, right = 25, top = 50, bottom = 70;
  const cv::Rect area(left, top, width - left - right, height - top - bottom);
  auto to_px = [&](double x, double y) {
    return cv::Point2d(area.x + (x - xr.lo) / (xr.hi - xr.lo) * area.width,
                       area.y + area.height - (y - yr.lo) / (yr.hi - yr.lo) * area.height);
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar black(0, 0, 0), grid(225, 225, 225);

  double xs = nice_step(xr.hi - xr.lo, 8), ys = nice_step(yr.hi - yr.lo, 7);
  for (double x = std::ceil(xr.lo / xs) * xs; x <= xr.hi + 1e-9 * xs; x += xs) {
    auto p = to_px(x, yr.lo);
    cv::line(img, {int(p.x), area.y}, {int(p.x), area.y + area.height}, grid, 1);
    std::string label = format_sig(std::abs(x) < 1e-12 * xs ? 0.0 : x, 4);
    cv::putText(img, label, {int(p.x) - 4 * int(label.size()), area.y + area.height + 22}, font, 0.45, black, 1,
                cv::LINE_AA);
  }
  for (double y = std::ceil(yr.lo / ys) * ys; y <= yr.hi + 1e-9 * ys; y += ys) {
    auto p = to_px(xr.lo, y);
    cv::line(img, {area.x, int(p.y)}, {area.x + area.width, int(p.y)}, grid, 1);
    std::string label = format_sig(std::abs(y) < 1e-12 * ys ? 0.0 : y, 4);
    cv::putText(img, label, {area.x - 10 - 8 * int(label.size()), int(p.y) + 5}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, area, black, 1);

  cv::Mat plot_area = img(area);
  auto clip = [&](cv::Point2d p) { return cv::Point(int(std::lround(p.x)) - area.x, int(std::lround(p.y)) - area.y); };
  for (auto& [x, c] : vlines_)
    dashed_line(plot_area, clip(to_px(x, yr.lo)), clip(to_px(x, yr.hi)), bgr(c), 1);
  for (auto& [y, c] : hlines_)
    dashed_line(plot_area, clip(to_px(xr.lo, y)), clip(to_px(xr.hi, y)), bgr(c), 1);
  for (const auto& s : series_) {
    const size_t n = std::min(s.x.size(), s.y.size());
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      auto p = clip(to_px(s.x[i], s.y[i]));
      if (s.is_line) {
        if (i + 1 < n && std::isfinite(s.x[i + 1]) && std::isfinite(s.y[i + 1])) {
          auto q = clip(to_px(s.x[i + 1], s.y[i + 1]));
          // Each segment dashed on its own: skipping every other segment lost whole parts of sparse curves.
          if (s.dashed) dashed_line(plot_area, p, q, bgr(s.colour), s.size);
          else cv::line(plot_area, p, q, bgr(s.colour), s.size, cv::LINE_AA);
        }
      } else {
        if (i < s.y_error.size() && std::isfinite(s.y_error[i]) && s.y_error[i] > 0) {
          auto lo = clip(to_px(s.x[i], s.y[i] - s.y_error[i])), hi = clip(to_px(s.x[i], s.y[i] + s.y_error[i]));
          cv::line(plot_area, lo, hi, bgr(s.colour), 1, cv::LINE_AA);
          cv::line(plot_area, lo - cv::Point(3, 0), lo + cv::Point(3, 0), bgr(s.colour), 1);
          cv::line(plot_area, hi - cv::Point(3, 0), hi + cv::Point(3, 0), bgr(s.colour), 1);
        }
        cv::circle(plot_area, p, s.size, bgr(s.colour), cv::FILLED, cv::LINE_AA);
      }
    }
  }

  cv::putText(img, title_, {left, 32}, font, 0.65, black, 1, cv::LINE_AA);
  cv::putText(img, x_label_, {area.x + area.width / 2 - 4 * int(x_label_.size()), height - 20}, font, 0.55, black, 1,
              cv::LINE_AA);
  cv::Mat ylabel(30, std::max(200, 11 * int(y_label_.size())), CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(ylabel, y_label_, {2, 21}, font, 0.55, black, 1, cv::LINE_AA);
  cv::rotate(ylabel, ylabel, cv::ROTATE_90_COUNTERCLOCKWISE);
  int ly = std::max(0, area.y + area.height / 2 - ylabel.rows / 2);
  int lh = std::min(ylabel.rows, height - ly);
  ylabel(cv::Rect(0, 0, ylabel.cols, lh)).copyTo(img(cv::Rect(4, ly, ylabel.cols, lh)));

  // The legend sits in the top-right corner, as wide as its longest label (long labels are cut).
  int label_width = 0;
  for (const auto& s : series_)
    if (!s.label.empty()) label_width = std::max(label_width, cv::getTextSize(s.label, font, 0.45, 1, nullptr).width);
  label_width = std::min(label_width, area.width / 2);
  int legend_y = area.y + 18;
  for (const auto& s : series_) {
    if (s.label.empty()) continue;
    cv::Point at(area.x + area.width - label_width - 44, legend_y);
    if (s.is_line)
      cv::line(img, at + cv::Point(0, -5), at + cv::Point(24, -5), bgr(s.colour), 2, cv::LINE_AA);
    else
      cv::circle(img, at + cv::Point(12, -5), 4, bgr(s.colour), cv::FILLED, cv::LINE_AA);
    cv::putText(img, s.label, at + cv::Point(32, 0), font, 0.45, black, 1, cv::LINE_AA);
    legend_y += 20;
  }
  for (const auto& t : texts_) {
    const auto p = to_px(t.x, t.y);
    cv::putText(img, t.label, {int(p.x) + 3, int(p.y) - 3}, font, 0.45, bgr(t.colour), 1, cv::LINE_AA);
  }
  return img;
}

}  // namespace cor

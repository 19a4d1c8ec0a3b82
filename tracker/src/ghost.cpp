#include "ghost.hpp"

#include <algorithm>
#include <cmath>

#include "median.hpp"

namespace cor::tracker {
namespace {
struct Disk {
  double x, y, r2;
};

double value_at(const cv::Mat& image, int y, int x) {
  switch (image.depth()) {
    case CV_8U: return image.at<uchar>(y, x);
    case CV_16U: return image.at<uint16_t>(y, x);
    default: return image.at<float>(y, x);
  }
}

void set_value(cv::Mat& image, int y, int x, double v) {
  switch (image.depth()) {
    case CV_8U: image.at<uchar>(y, x) = cv::saturate_cast<uchar>(v); break;
    case CV_16U: image.at<uint16_t>(y, x) = cv::saturate_cast<uint16_t>(v); break;
    default: image.at<float>(y, x) = static_cast<float>(v);
  }
}
}  // namespace

std::optional<GhostFreeReference> reference_without_ghost(const FrameSource& source, const cv::Mat& reference,
                                                          const std::vector<Detection>& detections, int samples,
                                                          double threshold_grey) {
  const size_t n = std::min<size_t>(std::max(3, samples), std::min(source.size(), detections.size()));
  if (n < 5) return std::nullopt;
  std::vector<size_t> indices;
  std::vector<std::optional<Disk>> disks;
  std::vector<double> areas;
  cv::Rect box;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = k * (detections.size() - 1) / (n - 1);
    indices.push_back(i);
    const Detection& d = detections[i];
    if (!d.found || (d.flags & kInconsistent) || !(d.diameter_px > 0)) {
      disks.emplace_back();
      continue;
    }
    // The blob's edge, its blur and a margin of two pixels.
    const double r = 0.65 * d.diameter_px + 2;
    disks.push_back(Disk{d.x_px, d.y_px, r * r});
    areas.push_back(d.area_px);
    const cv::Rect around(static_cast<int>(std::floor(d.x_px - r)), static_cast<int>(std::floor(d.y_px - r)),
                          static_cast<int>(std::ceil(2 * r)) + 1, static_cast<int>(std::ceil(2 * r)) + 1);
    box = box.area() ? (box | around) : around;
  }
  box &= cv::Rect(0, 0, reference.cols, reference.rows);
  if (areas.empty() || box.area() == 0) return std::nullopt;
  auto covers = [&](size_t k, int x, int y) {
    if (!disks[k]) return false;
    const double dx = x + 0.5 - disks[k]->x, dy = y + 0.5 - disks[k]->y;
    return dx * dx + dy * dy <= disks[k]->r2;
  };
  size_t most = 0;
  for (int y = box.y; y < box.br().y; ++y)
    for (int x = box.x; x < box.br().x; ++x) {
      size_t count = 0;
      for (size_t k = 0; k < n; ++k) count += covers(k, x, y);
      most = std::max(most, count);
    }
  if (10 * most < 4 * n) return std::nullopt;

  std::vector<cv::Mat> frames(n);
  for (size_t k = 0; k < n; ++k) {
    try {
      frames[k] = source.read(indices[k]);
    } catch (const std::exception&) {
      frames[k] = cv::Mat();  // unreadable: not a sample
    }
    if (!frames[k].empty() && frames[k].size() != reference.size()) frames[k] = cv::Mat();
  }
  // Frames' raw values to the reference's units: the same unless the reference is float grey levels.
  const double to_reference = reference.depth() == CV_32F ? 255.0 / source.full_scale() : 1.0;
  const double grey_per_unit = reference.depth() == CV_32F ? 1.0 : 255.0 / source.full_scale();
  GhostFreeReference out{reference.clone(), static_cast<double>(most) / static_cast<double>(n), 0};
  std::vector<double> clean;
  for (int y = box.y; y < box.br().y; ++y)
    for (int x = box.x; x < box.br().x; ++x) {
      clean.clear();
      bool covered = false;
      for (size_t k = 0; k < n; ++k) {
        const bool here = covers(k, x, y);
        covered = covered || here;
        if (!here && !frames[k].empty()) clean.push_back(value_at(frames[k], y, x) * to_reference);
      }
      if (!covered || clean.size() < 3) continue;
      const double v = median_in_place(clean);
      if (std::abs(v - value_at(reference, y, x)) * grey_per_unit > threshold_grey) ++out.changed_px;
      set_value(out.image, y, x, v);
    }
  const double particle_area = *median_of(areas);
  if (static_cast<double>(out.changed_px) < 0.25 * particle_area) return std::nullopt;
  return out;
}

}  // namespace cor::tracker

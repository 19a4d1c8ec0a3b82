#include "synth_scene.hpp"

#include <algorithm>
#include <cmath>

namespace cor::tracker::synth_scene {
namespace {
// The length of [a0, a1) inside the pixel [i, i + 1).
double overlap(double a0, double a1, int i) { return std::max(0.0, std::min(a1, i + 1.0) - std::max(a0, double(i))); }

// Signed distance (px, approximate: exact on the axes) from p to the ellipse's edge, <0 inside.
double ellipse_distance(cv::Point2d p, cv::Point2d c, double ax, double ay) {
  const double dx = (p.x - c.x) / ax, dy = (p.y - c.y) / ay;
  const double rho = std::sqrt(dx * dx + dy * dy);
  if (rho < 1e-12) return -std::min(ax, ay);
  // Along the ray from the centre: the edge is at 1/rho of the way; scale by the ray's length.
  const double ray = std::hypot(p.x - c.x, p.y - c.y);
  return ray * (1 - 1 / rho);
}

double smoothstep01(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * (3 - 2 * u);
}
}  // namespace

void fill_rect(cv::Mat& plane, double x0, double y0, double x1, double y1, double level, int row_lo, int row_hi) {
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0))), ix1 = std::min(plane.cols, static_cast<int>(std::ceil(x1)));
  const int iy0 = std::max({0, row_lo, static_cast<int>(std::floor(y0))});
  const int iy1 = std::min({plane.rows, row_hi, static_cast<int>(std::ceil(y1))});
  for (int y = iy0; y < iy1; ++y) {
    const double fy = overlap(y0, y1, y);
    float* row = plane.ptr<float>(y);
    for (int x = ix0; x < ix1; ++x) {
      const double a = fy * overlap(x0, x1, x);
      row[x] = static_cast<float>(row[x] * (1 - a) + level * a);
    }
  }
}

void fill_ellipse(cv::Mat& plane, cv::Point2d c, double ax, double ay, double level) {
  const int ix0 = std::max(0, static_cast<int>(std::floor(c.x - ax - 1)));
  const int ix1 = std::min(plane.cols, static_cast<int>(std::ceil(c.x + ax + 1)));
  const int iy0 = std::max(0, static_cast<int>(std::floor(c.y - ay - 1)));
  const int iy1 = std::min(plane.rows, static_cast<int>(std::ceil(c.y + ay + 1)));
  for (int y = iy0; y < iy1; ++y) {
    float* row = plane.ptr<float>(y);
    for (int x = ix0; x < ix1; ++x) {
      const double a = std::clamp(0.5 - ellipse_distance({x + 0.5, y + 0.5}, c, ax, ay), 0.0, 1.0);
      if (a > 0) row[x] = static_cast<float>(row[x] * (1 - a) + level * a);
    }
  }
}

double shadow_factor(cv::Point2d p, cv::Point2d c, double ax, double ay, double soft, double darkening) {
  const double e = ellipse_distance(p, c, ax, ay);
  return 1 - darkening * smoothstep01(0.5 - e / std::max(soft, 1e-6));
}

void darken_ellipse(cv::Mat& plane, cv::Point2d c, double ax, double ay, double soft, double darkening, int row_lo,
                    int row_hi) {
  const double reach = soft / 2 + 1;
  const int ix0 = std::max(0, static_cast<int>(std::floor(c.x - ax - reach)));
  const int ix1 = std::min(plane.cols, static_cast<int>(std::ceil(c.x + ax + reach)));
  const int iy0 = std::max({0, row_lo, static_cast<int>(std::floor(c.y - ay - reach))});
  const int iy1 = std::min({plane.rows, row_hi, static_cast<int>(std::ceil(c.y + ay + reach))});
  for (int y = iy0; y < iy1; ++y) {
    float* row = plane.ptr<float>(y);
    for (int x = ix0; x < ix1; ++x)
      row[x] = static_cast<float>(row[x] * shadow_factor({x + 0.5, y + 0.5}, c, ax, ay, soft, darkening));
  }
}

cv::Point2d Lens::distort(cv::Point2d u) const {
  const double f = width, cx = width / 2.0, cy = height / 2.0;
  const double xn = (u.x - cx) / f, yn = (u.y - cy) / f;
  const double g = 1 + k1 * (xn * xn + yn * yn);
  return {cx + f * xn * g, cy + f * yn * g};
}

cv::Point2d Lens::undistort(cv::Point2d d) const {
  const double f = width, cx = width / 2.0, cy = height / 2.0;
  const double xd = (d.x - cx) / f, yd = (d.y - cy) / f;
  double xu = xd, yu = yd;
  for (int i = 0; i < 50; ++i) {
    const double g = 1 + k1 * (xu * xu + yu * yu);
    const double nx = xd / g, ny = yd / g;
    const bool done = std::abs(nx - xu) + std::abs(ny - yu) < 1e-15;
    xu = nx, yu = ny;
    if (done) break;
  }
  return {cx + f * xu, cy + f * yu};
}

bool Lens::monotonic() const {
  // r_d = r_u (1 + k1 r_u^2) must increase out to the corners: 1 + 3 k1 r_u^2 > 0; keep a margin.
  const double r2 = 0.25 + std::pow(height / 2.0 / width, 2);
  return 1 + 3 * k1 * r2 * 1.2 > 0.2;
}

void Lens::maps(cv::Mat& map_x, cv::Mat& map_y) const {
  map_x.create(height, width, CV_32F);
  map_y.create(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    float* mx = map_x.ptr<float>(y);
    float* my = map_y.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const cv::Point2d u = undistort({x + 0.5, y + 0.5});
      mx[x] = static_cast<float>(u.x - 0.5);  // remap's coordinates put a pixel's centre at integers
      my[x] = static_cast<float>(u.y - 0.5);
    }
  }
}

}  // namespace cor::tracker::synth_scene

#pragma once
// Drawing primitives of the rendered drop test's scene (internal to the tracker library): antialiased
// rectangles and ellipses, soft multiplicative shadows, and the lens distortion's maps. Images are float
// planes in 8-bit grey units; coordinates in pixels with a pixel's centre at (i + 0.5, j + 0.5).
#include <opencv2/core.hpp>

namespace cor::tracker::synth_scene {

// An axis-aligned rectangle [x0, x1) x [y0, y1) painted with `level`, edges antialiased by the pixel area
// covered; only rows in [row_lo, row_hi).
void fill_rect(cv::Mat& plane, double x0, double y0, double x1, double y1, double level, int row_lo = 0,
               int row_hi = 1 << 30);

// An axis-aligned ellipse (centre, semi-axes) painted with `level`, its edge antialiased over one pixel.
void fill_ellipse(cv::Mat& plane, cv::Point2d centre, double ax, double ay, double level);

// A soft shadow: the light is multiplied by 1 - darkening * p, p = 1 inside the ellipse's core and falling
// smoothly to 0 across a band `soft` px wide centred on the ellipse's edge; only rows in [row_lo, row_hi).
void darken_ellipse(cv::Mat& plane, cv::Point2d centre, double ax, double ay, double soft, double darkening,
                    int row_lo, int row_hi);
// The factor a shadow leaves at a point (1 at and beyond the soft edge).
double shadow_factor(cv::Point2d p, cv::Point2d centre, double ax, double ay, double soft, double darkening);

// Radial distortion x_d = x_u (1 + k1 r^2), normalised by f = width from the image centre.
struct Lens {
  double k1 = 0;
  int width = 0, height = 0;
  cv::Point2d distort(cv::Point2d undistorted) const;
  cv::Point2d undistort(cv::Point2d distorted) const;  // fixed-point inversion
  // The largest normalised radius in the image, and whether the mapping is monotonic out to it.
  bool monotonic() const;
  // cv::remap maps: for each output (distorted) pixel, where in the undistorted image it samples.
  void maps(cv::Mat& map_x, cv::Mat& map_y) const;
};

}  // namespace cor::tracker::synth_scene

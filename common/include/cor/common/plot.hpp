#pragma once
// Small line/scatter plots rendered with OpenCV into PNG, so that every module can leave a picture of
// its result without a Python stack. Axes get "nice" ticks; series get a legend.
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cor {

struct Rgb {
  unsigned char r, g, b;
};

// A palette of distinguishable colours (Tableau 10), indexed modulo its size.
Rgb palette(size_t index);

class Plot {
 public:
  Plot(std::string title, std::string x_label, std::string y_label);

  Plot& line(const std::vector<double>& x, const std::vector<double>& y, Rgb colour, std::string label = {},
             int thickness = 2, bool dashed = false);
  // Points, optionally with vertical error bars (same length as y, or empty).
  Plot& points(const std::vector<double>& x, const std::vector<double>& y, Rgb colour, std::string label = {},
               const std::vector<double>& y_error = {}, int radius = 3);
  Plot& vertical_line(double x, Rgb colour, bool dashed = true);
  Plot& horizontal_line(double y, Rgb colour, bool dashed = true);
  // A label whose lower-left corner is at (x, y) in data units.
  Plot& text(double x, double y, std::string label, Rgb colour);
  Plot& x_range(double lo, double hi);
  Plot& y_range(double lo, double hi);

  void save_png(const std::filesystem::path& path, int width = 1000, int height = 650) const;  // atomic
  cv::Mat render(int width = 1000, int height = 650) const;  // BGR, for stacking panels

 private:
  struct Series {
    std::vector<double> x, y, y_error;
    Rgb colour;
    std::string label;
    bool is_line;
    int size;
    bool dashed;
  };
  std::string title_, x_label_, y_label_;
  std::vector<Series> series_;
  std::vector<std::pair<double, Rgb>> vlines_, hlines_;
  struct Text {
    double x, y;
    std::string label;
    Rgb colour;
  };
  std::vector<Text> texts_;
  std::optional<std::pair<double, double>> x_range_, y_range_;
};

}  // namespace cor

#include "lens.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>

#include "cor/common/error.hpp"

namespace cor::tracker {
namespace {

struct Camera {
  cv::Mat matrix, distortion;
};

// OpenCV's calibration output (the calibration sample and calibrateCamera users write
// "camera_matrix" and "distortion_coefficients"; "cameraMatrix"/"dist_coeffs" are accepted too).
Camera read_calibration(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) throw SettingError("lens.calibration_file", file.string() + ": no such file");
  cv::FileStorage fs;
  try {
    fs.open(file.string(), cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw SettingError("lens.calibration_file", file.string() + ": not an OpenCV calibration file: " + e.what());
  }
  if (!fs.isOpened()) throw SettingError("lens.calibration_file", file.string() + ": cannot be read as YAML/XML");
  Camera c;
  for (const char* name : {"camera_matrix", "cameraMatrix", "K"})
    if (!fs[name].empty()) fs[name] >> c.matrix;
  for (const char* name : {"distortion_coefficients", "dist_coeffs", "distCoeffs", "D"})
    if (!fs[name].empty()) fs[name] >> c.distortion;
  if (c.matrix.rows != 3 || c.matrix.cols != 3 || c.distortion.empty())
    throw SettingError("lens.calibration_file", file.string() + ": needs a 3x3 camera_matrix and distortion_coefficients");
  c.matrix.convertTo(c.matrix, CV_64F);
  c.distortion.convertTo(c.distortion, CV_64F);
  return c;
}

Camera camera_of(const LensOptions& lens, cv::Size size) {
  if (!lens.calibration_file.empty()) return read_calibration(lens.calibration_file);
  const double f = size.width, cx = 0.5 * size.width, cy = 0.5 * size.height;
  Camera c;
  c.matrix = (cv::Mat_<double>(3, 3) << f, 0, cx, 0, f, cy, 0, 0, 1);
  c.distortion = (cv::Mat_<double>(1, 4) << lens.k1, 0, 0, 0);
  return c;
}
}  // namespace

void undistort_detections(const LensOptions& lens, cv::Size size, std::vector<Detection>& detections) {
  if (!lens.active()) return;
  const Camera camera = camera_of(lens, size);
  std::vector<cv::Point2d> distorted, ideal;
  std::vector<size_t> which;
  for (size_t i = 0; i < detections.size(); ++i)
    if (detections[i].found) distorted.emplace_back(detections[i].x_px, detections[i].y_px), which.push_back(i);
  if (distorted.empty()) return;
  // Pixel centres are at (i + 0.5, j + 0.5) here and at (i, j) in OpenCV's camera model.
  for (auto& p : distorted) p -= cv::Point2d(0.5, 0.5);
  cv::undistortPoints(distorted, ideal, camera.matrix, camera.distortion, cv::noArray(), camera.matrix,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-9));
  for (size_t k = 0; k < which.size(); ++k) {
    Detection& d = detections[which[k]];
    const double dy = ideal[k].y + 0.5 - d.y_px;
    d.x_px = ideal[k].x + 0.5;
    d.y_px += dy;
    d.bottom_px += dy;
  }
}

}  // namespace cor::tracker

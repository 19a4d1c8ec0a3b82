// The plugin behind cor/common/image_io.hpp: the only code linked with OpenCV's imgcodecs and videoio.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>

#include "cor/common/image_io.hpp"

namespace {
using namespace cor::image_io;

class CaptureVideo : public Video {
 public:
  explicit CaptureVideo(cv::VideoCapture capture) : capture_(std::move(capture)) {}
  bool grab() override { return capture_.grab(); }
  bool read(cv::Mat& frame) override { return capture_.read(frame); }
  bool set(int property, double value) override { return capture_.set(property, value); }
  double get(int property) const override { return capture_.get(property); }
  std::string backend() const override { return capture_.getBackendName(); }

 private:
  cv::VideoCapture capture_;
};

class OpenCvPlugin : public Plugin {
 public:
  cv::Mat read(const std::string& file, int flags) const override { return cv::imread(file, flags); }
  size_t count_pages(const std::string& file, int flags) const override { return cv::imcount(file, flags); }
  bool read_pages(const std::string& file, std::vector<cv::Mat>& pages, int start, int count,
                  int flags) const override {
    return cv::imreadmulti(file, pages, start, count, flags);
  }
  bool write(const std::string& file, const cv::Mat& image, const std::vector<int>& params) const override {
    return cv::imwrite(file, image, params);
  }
  OpenedVideo open_video(const std::string& file) const override {
    const bool ffmpeg = cv::videoio_registry::hasBackend(cv::CAP_FFMPEG);
    OpenedVideo opened{nullptr, ffmpeg ? "FFmpeg" : "any"};
    cv::VideoCapture capture;
    if (capture.open(file, ffmpeg ? cv::CAP_FFMPEG : cv::CAP_ANY) && capture.isOpened())
      opened.video = std::make_unique<CaptureVideo>(std::move(capture));
    return opened;
  }
};
}  // namespace

extern "C" __attribute__((visibility("default"))) const Plugin* cor_image_io_plugin() {
  static const OpenCvPlugin plugin;
  return &plugin;
}

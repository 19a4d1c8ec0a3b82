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

class OpenCvVideoWriter : public VideoWriter {
 public:
  explicit OpenCvVideoWriter(cv::VideoWriter writer) : writer_(std::move(writer)) {}
  void write(const cv::Mat& frame) override { writer_.write(frame); }
  void release() override { writer_.release(); }

 private:
  cv::VideoWriter writer_;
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
  std::unique_ptr<VideoWriter> open_video_writer(const std::string& file, const std::string& fourcc, double fps,
                                                 cv::Size size, bool colour) const override {
    if (fourcc.size() != 4) return nullptr;
    const int code = cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]);
    const int api = cv::videoio_registry::hasBackend(cv::CAP_FFMPEG) ? cv::CAP_FFMPEG : cv::CAP_ANY;
    cv::VideoWriter writer;
    if (!writer.open(file, api, code, fps, size, colour) || !writer.isOpened()) return nullptr;
    return std::make_unique<OpenCvVideoWriter>(std::move(writer));
  }
};
}  // namespace

extern "C" __attribute__((visibility("default"))) const Plugin* cor_image_io_plugin() {
  static const OpenCvPlugin plugin;
  return &plugin;
}

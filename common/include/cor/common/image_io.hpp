#pragma once
// Image files and videos through OpenCV's imgcodecs and videoio, which live in a plugin
// (libcor_image_io.so) loaded on first use. Linked into the program, those two modules bring in some 220
// shared libraries (GDAL, FFmpeg, GStreamer...) whose loading costs every start of `cor` 120-200 ms of
// CPU, also for the commands and the formats (MRAW, BMP) that never decode an image through them.
// The flags are OpenCV's (cv::IMREAD_*, cv::IMWRITE_*, cv::CAP_PROP_*; their headers only define them).
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace cor::image_io {

// cv::imread: an empty image when the file cannot be decoded; throws cor::Error "FILE: no such file" when
// it does not exist (and for a directory).
cv::Mat read(const std::filesystem::path& file, int flags);
void require_file(const std::filesystem::path& file);
// cv::imcount and cv::imreadmulti (the pages of a multi-page TIFF); count_pages checks the file as read does.
size_t count_pages(const std::filesystem::path& file, int flags);
bool read_pages(const std::filesystem::path& file, std::vector<cv::Mat>& pages, int start, int count, int flags);
// cv::imwrite: false when the encoder fails.
bool write(const std::filesystem::path& file, const cv::Mat& image, const std::vector<int>& params = {});

// A video being decoded (cv::VideoCapture's calls).
class Video {
 public:
  virtual ~Video() = default;
  virtual bool grab() = 0;
  virtual bool read(cv::Mat& frame) = 0;
  virtual bool set(int property, double value) = 0;
  virtual double get(int property) const = 0;
  virtual std::string backend() const = 0;
};

struct OpenedVideo {
  std::unique_ptr<Video> video;  // null when the backend does not read the file
  std::string backend_tried;     // "FFmpeg" when OpenCV has it (it reads every common container), else "any"
};
// Throws cor::Error when the plugin cannot be loaded; OpenCV's exceptions pass through.
OpenedVideo open_video(const std::filesystem::path& file);

// A video being encoded (cv::VideoWriter's calls).
class VideoWriter {
 public:
  virtual ~VideoWriter() = default;
  virtual void write(const cv::Mat& frame) = 0;
  virtual void release() = 0;
};
// A writer for `file` (the container from its extension) with a four-character codec code ("mp4v",
// "MJPG"), through FFmpeg when OpenCV has it; null when OpenCV cannot encode it. Throws cor::Error when
// the plugin cannot be loaded.
std::unique_ptr<VideoWriter> open_video_writer(const std::filesystem::path& file, const std::string& fourcc, double fps,
                                               cv::Size size, bool colour);

// What the plugin exports (its one C symbol returns it); not for callers.
class Plugin {
 public:
  virtual ~Plugin() = default;
  virtual cv::Mat read(const std::string& file, int flags) const = 0;
  virtual size_t count_pages(const std::string& file, int flags) const = 0;
  virtual bool read_pages(const std::string& file, std::vector<cv::Mat>& pages, int start, int count,
                          int flags) const = 0;
  virtual bool write(const std::string& file, const cv::Mat& image, const std::vector<int>& params) const = 0;
  virtual OpenedVideo open_video(const std::string& file) const = 0;
  virtual std::unique_ptr<VideoWriter> open_video_writer(const std::string& file, const std::string& fourcc,
                                                         double fps, cv::Size size, bool colour) const = 0;
};

}  // namespace cor::image_io

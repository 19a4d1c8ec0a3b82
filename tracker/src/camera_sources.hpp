#pragma once
// Frame sources beyond image folders: Photron .cih/.cihx + .mraw recordings, video files (OpenCV
// VideoCapture) and multi-page TIFF stacks. All are thread-safe for read(); Photron files are read in any
// order, videos and TIFF stacks are best read forward (random_access() is false).
#include <filesystem>
#include <memory>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>
#include <string>
#include <vector>

#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {
namespace libav {
class Video;
}

// What a Photron camera header says about its .mraw file.
struct MrawHeader {
  std::filesystem::path header_file;  // the .cih or .cihx
  std::filesystem::path data_file;    // the .mraw beside it
  int width = 0, height = 0;
  long total_frames = 0;
  long start_frame = 0;  // the first saved frame's number in the recording
  long frame_step = 1;   // every frame_step-th camera frame was saved ("Save Step", skipFrame)
  double record_rate_fps = 0;
  std::optional<double> shutter_s;
  int storage_bits = 0;    // bits per pixel in the .mraw: 8, 12 (packed) or 16
  int effective_bits = 0;  // significant bits of each pixel
  bool effective_high = false;  // the significant bits are the top ones (EffectiveBit Side: Higher)
  std::string camera;

  size_t frame_bytes() const { return static_cast<size_t>(width) * height * storage_bits / 8; }
  double full_scale() const { return static_cast<double>((1L << effective_bits) - 1); }
};

// Parses a .cih (text "key : value" lines) or .cihx (binary with an XML <cih> block) by its
// extension and validates what the reader relies on; the data file is the same name with .mraw.
MrawHeader read_photron_header(const std::filesystem::path& header_file);

// The .cih/.cihx beside a .mraw (same name), or an error naming what was looked for.
std::filesystem::path photron_header_for(const std::filesystem::path& mraw_file);

class MrawFile;

// How frames come out of the .mraw. Neither reads the file whole; both are thread-safe.
// positional_read: pread() of each frame. On this project's 2-core VM it decodes 1152x864 8-bit frames
//   about 8x faster than through a mapping (page faults and 4 KiB TLB misses dominate there).
// memory_map: a read-only mmap; a decoded frame's pages are released (MADV_DONTNEED) so that the
//   resident size stays small over gigabytes.
enum class MrawAccess { positional_read, memory_map };

class MrawSource : public FrameSource {
 public:
  explicit MrawSource(const std::filesystem::path& header_file, MrawAccess access = MrawAccess::positional_read);
  ~MrawSource() override;
  size_t size() const override { return static_cast<size_t>(header_.total_frames); }
  long frame_number(size_t i) const override {
    return header_.start_frame + static_cast<long>(i) * header_.frame_step;
  }
  cv::Mat read(size_t i) const override;
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override;
  bool reads_part_of_frames() const override { return true; }
  double full_scale() const override { return header_.full_scale(); }
  std::optional<double> fps() const override { return header_.record_rate_fps; }
  std::string describe(size_t i) const override;
  std::string description() const override;
  std::vector<std::pair<std::string, std::string>> metadata() const override;
  const MrawHeader& header() const { return header_; }

 private:
  // Decodes pixels [first_pixel, first_pixel + count) of frame i (in raster order) into `frame`.
  void read_pixels(size_t i, size_t first_pixel, size_t count, cv::Mat& frame) const;

  MrawHeader header_;
  MrawAccess access_;
  std::unique_ptr<MrawFile> file_;
};

// A video file through FFmpeg's decoder directly (libav_video.hpp: the frames as planes, BGR made only
// for the rows read, as OpenCV makes it), else OpenCV's VideoCapture (FFmpeg, GStreamer, OpenCV's
// MJPEG). Decoding is sequential by nature. After preload(), a video whose frames fit kInMemoryBytes is
// decoded once, in order, into memory; a longer one read directly is streamed: decoded in order as it
// is read, into a few reused buffers (the memory does not grow with the recording), the frames read
// before the first jump back (the samples of the channel choice and the reference, read again and
// again) kept, and a jump back decodes again from the start. Through OpenCV, frames are read in order
// with a small cache of recent frames, and a jump seeks (verified; a backend that cannot seek exactly
// is re-opened and decoded forward).
class VideoSource : public FrameSource {
 public:
  // `in_memory_bytes`: the most that the decoded frames kept whole may take (kInMemoryBytes; 0: streamed).
  explicit VideoSource(const std::filesystem::path& file, size_t in_memory_bytes = kInMemoryBytes);
  ~VideoSource() override;
  size_t size() const override { return frames_; }
  long frame_number(size_t i) const override { return static_cast<long>(i); }
  cv::Mat read(size_t i) const override;
  cv::Mat read_native(size_t i) const override;
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override;
  bool reads_part_of_frames() const override { return preloaded_ || stream_ != nullptr; }
  // Which decoder reads the file: "FFmpeg (libavcodec, read directly)" or OpenCV's backend's name.
  const std::string& backend() const { return backend_; }
  bool colour() const override { return colour_; }
  bool random_access() const override { return preloaded_; }
  double full_scale() const override { return 255.0; }
  void preload(const std::function<void(size_t, size_t)>& progress) override;
  // The memory that the decoded frames of a video kept whole may take (bytes); a longer recording is
  // decoded as it is read. First touching memory costs 3-27 ms per MB on this project's VM, decoding a
  // full-HD H.264 frame ~5 ms of CPU: above a few hundred frames, decoding twice is cheaper.
  static constexpr size_t kInMemoryBytes = size_t{256} << 20;
  // Of a streamed video, the frames kept (those read before the first jump back) at most.
  static constexpr size_t kKeptFrames = 64;
  // Whether the video is streamed (see above).
  bool streamed() const { return stream_ != nullptr; }
  std::optional<double> fps() const override { return fps_; }
  std::string describe(size_t i) const override;
  std::string description() const override { return "video " + file_.string(); }
  std::vector<std::pair<std::string, std::string>> metadata() const override;

 private:
  struct Decoder;
  struct Stream;
  void preload_direct(const std::function<void(size_t, size_t)>& progress);
  const unsigned char* direct_planes(size_t i) const;
  // Frame i's planes, kept alive while the caller holds them (preloaded: the arena's; streamed: a buffer).
  std::shared_ptr<const unsigned char> planes_of(size_t i) const;
  std::shared_ptr<const unsigned char> stream_planes(size_t i) const;
  bool read_direct_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const;
  cv::Mat bgr_buffer() const;

  std::filesystem::path file_;
  size_t in_memory_bytes_;
  size_t frames_ = 0;
  std::optional<double> fps_;
  std::string backend_;
  bool colour_ = false;
  bool preloaded_ = false;
  std::vector<cv::Mat> frames_in_memory_;  // every frame as decoded, once preloaded
  std::shared_ptr<class HugePageArena> arena_;  // their memory
  mutable std::mutex mutex_;  // guards decoder_: VideoCapture is neither thread-safe nor random access
  std::unique_ptr<Decoder> decoder_;
  std::unique_ptr<libav::Video> direct_;  // FFmpeg directly, when it reads the file (else OpenCV)
  std::unique_ptr<Stream> stream_;        // a direct video over kInMemoryBytes, after preload
  std::string direct_failure_;            // why not, or why its frames end early (then under decoded_mutex_)
  std::thread decoding_;                  // decodes into arena_ (as planes) after preload
  std::atomic<bool> stop_decoding_{false};
  std::atomic<size_t> direct_frames_{0};  // frames decoded so far
  bool decoding_done_ = false;            // guarded by decoded_mutex_
  mutable std::mutex decoded_mutex_;
  mutable std::condition_variable decoded_changed_;
  mutable std::mutex buffers_mutex_;      // guards bgr_buffers_
  mutable std::vector<cv::Mat> bgr_buffers_;  // BGR images reused from read to read
};

// A multi-page TIFF, one frame per page. Pages are decoded in chunks (OpenCV reaches page i by walking
// the page directory from the start, so one page per call would cost O(n^2) over a long stack).
class TiffStackSource : public FrameSource {
 public:
  explicit TiffStackSource(const std::filesystem::path& file);
  size_t size() const override { return pages_; }
  long frame_number(size_t i) const override { return static_cast<long>(i); }
  cv::Mat read(size_t i) const override;
  cv::Mat read_native(size_t i) const override;
  bool colour() const override { return colour_; }
  bool random_access() const override { return false; }  // its chunk cache holds one run of pages
  double full_scale() const override { return full_scale_; }
  std::string describe(size_t i) const override;
  std::string description() const override { return "TIFF stack " + file_.string(); }

 private:
  std::vector<cv::Mat> decode_pages(size_t first, size_t count) const;

  std::filesystem::path file_;
  size_t pages_ = 0;
  size_t chunk_ = 1;
  double full_scale_ = 255;
  bool colour_ = false;
  mutable std::mutex mutex_;  // guards the chunk cache
  mutable size_t cached_first_ = 0;
  mutable std::vector<cv::Mat> cached_;
};

}  // namespace cor::tracker

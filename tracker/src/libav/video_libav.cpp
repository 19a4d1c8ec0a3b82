// The cor_video_libav module (see ../libav_video.hpp): FFmpeg's demuxer and decoder, the frames kept
// as planes, BGR made by libswscale exactly as OpenCV 4's FFmpeg backend makes it (the coded size,
// SWS_BICUBIC, BGR24 rows aligned to 32 pixels), row slices at a time.
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/display.h>
#include <libavutil/imgutils.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>

#include "../libav_video.hpp"

namespace cor::tracker::libav {
namespace {

std::string av_message(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}

double ratio(AVRational r) { return r.num == 0 || r.den == 0 ? 0.0 : static_cast<double>(r.num) / r.den; }

class LibavVideo final : public Video {
 public:
  ~LibavVideo() override {
    for (SwsContext* c : contexts_) sws_freeContext(c);
    av_frame_free(&frame_);
    av_packet_free(&packet_);
    avcodec_free_context(&codec_);
    avformat_close_input(&format_);
  }

  // Null (and `why`) when this file's frames cannot be given exactly as OpenCV gives them.
  static std::unique_ptr<LibavVideo> open(const std::filesystem::path& file, std::string& why) {
    std::unique_ptr<LibavVideo> v(new LibavVideo);
    if (!v->start(file, why)) return nullptr;
    return v;
  }

  int width() const override { return width_; }
  int height() const override { return height_; }
  double fps() const override { return fps_; }
  long frame_count() const override { return frame_count_; }
  size_t frame_bytes() const override { return frame_bytes_; }
  int row_alignment() const override { return 1 << chroma_shift_; }
  int coded_height() const override { return coded_height_; }
  std::string error() const override { return error_; }

  bool next(unsigned char* planes) override {
    if (!first_.empty()) {  // the frame decoded by the check in open()
      std::memcpy(planes, first_.data(), frame_bytes_);
      first_ = {};
      return true;
    }
    if (!decode()) return false;
    pack(planes);
    return true;
  }

  bool skip() override {
    if (!first_.empty()) {
      first_ = {};
      return true;
    }
    return decode();
  }

  bool rewind() override {
    first_ = {};
    if (first_pts_ == AV_NOPTS_VALUE) return refuse_rewind("the first frame has no time stamp");
    const int code = av_seek_frame(format_, stream_, first_pts_, AVSEEK_FLAG_BACKWARD);
    if (code < 0) return refuse_rewind("FFmpeg cannot seek back to the start: " + av_message(code));
    avcodec_flush_buffers(codec_);
    flushed_ = false;
    error_.clear();
    if (!decode()) return refuse_rewind("no frame after seeking back to the start");
    if (frame_->best_effort_timestamp != first_pts_) return refuse_rewind("seeking back did not land on the first frame");
    first_.resize(frame_bytes_ + 64);
    pack(first_.data());
    return true;
  }

  size_t bgr_step() const override { return 3 * static_cast<size_t>(FFALIGN(coded_width_, 32)); }

  // Converted as OpenCV converts: the coded width, into rows at least as long as OpenCV's BGR image's
  // (its SIMD rows depend on the width and the row step).
  void bgr_rows(const unsigned char* planes, int first, int count, unsigned char* bgr, size_t step) const override {
    const uint8_t* src[4] = {};
    int src_step[4] = {};
    for (int p = 0; p < planes_; ++p) {
      const int shift = p == 0 || p == 3 ? 0 : chroma_shift_;
      src[p] = planes + plane_offset_[p] + static_cast<size_t>(first >> shift) * plane_step_[p];
      src_step[p] = static_cast<int>(plane_step_[p]);
    }
    uint8_t* dst[4] = {bgr};
    const int dst_step[4] = {static_cast<int>(std::max(step, bgr_step()))};
    SwsContext* context = take_context();
    // A slice is given as rows from 0 of an image that starts at the slice (the unscaled YUV -> BGR
    // converters treat rows pairwise; open() checked that slices give the whole-frame conversion).
    sws_scale(context, src, src_step, 0, count, dst, dst_step);
    give_back(context);
  }

 private:
  LibavVideo() = default;

  bool start(const std::filesystem::path& file, std::string& why) {
    int code = avformat_open_input(&format_, file.c_str(), nullptr, nullptr);
    if (code < 0) return refuse(why, "FFmpeg cannot open it: " + av_message(code));
    // The stream probe decodes frames (~140 ms for a phone video here); an MP4/MOV index already says
    // what OpenCV's probe would find for the video (codec, size, the frame count and mean rate).
    if (!indexed_mp4() && (code = avformat_find_stream_info(format_, nullptr)) < 0)
      return refuse(why, "FFmpeg finds no stream information: " + av_message(code));
    const AVCodec* decoder = nullptr;
    stream_ = av_find_best_stream(format_, AVMEDIA_TYPE_VIDEO, -1, -1, &decoder, 0);
    if (stream_ < 0 || !decoder) return refuse(why, "FFmpeg finds no video stream it decodes");
    AVStream* stream = format_->streams[stream_];
    if (const uint8_t* matrix = av_stream_get_side_data(stream, AV_PKT_DATA_DISPLAYMATRIX, nullptr)) {
      const double degrees = av_display_rotation_get(reinterpret_cast<const int32_t*>(matrix));
      if (std::isfinite(degrees) && std::lround(degrees) % 360 != 0)
        return refuse(why, "the video is to be shown rotated (OpenCV rotates its frames)");
    }
    codec_ = avcodec_alloc_context3(decoder);
    if (!codec_ || avcodec_parameters_to_context(codec_, stream->codecpar) < 0)
      return refuse(why, "FFmpeg cannot set up its decoder");
    codec_->thread_count = 0;  // FFmpeg's choice (one per core); decoding is bit-exact for any count
    codec_->thread_type = FF_THREAD_FRAME | FF_THREAD_SLICE;
    if ((code = avcodec_open2(codec_, decoder, nullptr)) < 0)
      return refuse(why, "FFmpeg cannot open its " + std::string(decoder->name) + " decoder: " + av_message(code));
    packet_ = av_packet_alloc();
    frame_ = av_frame_alloc();
    if (!packet_ || !frame_) return refuse(why, "out of memory");

    // The frame rate and count as OpenCV's FFmpeg backend reads them (CAP_PROP_FPS, CAP_PROP_FRAME_COUNT).
    constexpr double eps_zero = 0.000025;
    fps_ = ratio(stream->avg_frame_rate);
    if (fps_ < eps_zero) fps_ = ratio(av_guess_frame_rate(format_, stream, nullptr));
    if (fps_ < eps_zero) fps_ = 1.0 / ratio(stream->time_base);
    frame_count_ = static_cast<long>(stream->nb_frames);
    if (frame_count_ == 0) {
      double seconds = static_cast<double>(format_->duration) / AV_TIME_BASE;
      if (seconds < eps_zero) seconds = static_cast<double>(stream->duration) * ratio(stream->time_base);
      frame_count_ = static_cast<long>(std::floor(seconds * fps_ + 0.5));
    }

    if (!decode()) return refuse(why, "FFmpeg decodes no frame" + (error_.empty() ? "" : ": " + error_));
    const auto format = static_cast<AVPixelFormat>(frame_->format);
    const AVPixFmtDescriptor* desc = av_pix_fmt_desc_get(format);
    if (!desc || (desc->flags & (AV_PIX_FMT_FLAG_HWACCEL | AV_PIX_FMT_FLAG_PAL | AV_PIX_FMT_FLAG_BITSTREAM)))
      return refuse(why, "pixel format " + std::string(desc ? desc->name : "unknown") + " is not read directly");
    width_ = frame_->width, height_ = frame_->height;
    coded_width_ = codec_->coded_width > 0 ? codec_->coded_width : width_;
    coded_height_ = codec_->coded_height > 0 ? codec_->coded_height : height_;
    if (coded_width_ < width_ || coded_height_ < height_ || (coded_height_ & 1) || (coded_width_ & 1))
      return refuse(why, "frame size " + std::to_string(width_) + "x" + std::to_string(height_) + " is not read directly");
    pixel_format_ = format;
    first_pts_ = frame_->best_effort_timestamp;
    chroma_shift_ = desc->log2_chroma_h;
    planes_ = av_pix_fmt_count_planes(format);
    size_t offset = 0;
    for (int p = 0; p < planes_; ++p) {
      const int line = av_image_get_linesize(format, coded_width_, p);
      if (line <= 0 || line > frame_->linesize[p]) return refuse(why, "unexpected plane layout");
      const int shift = p == 0 || p == 3 ? 0 : chroma_shift_;
      plane_step_[p] = static_cast<size_t>(line);
      plane_rows_[p] = -((-coded_height_) >> shift);
      plane_offset_[p] = offset;
      offset += plane_step_[p] * static_cast<size_t>(plane_rows_[p]);
    }
    frame_bytes_ = offset;
    first_.resize(frame_bytes_ + 64);  // libswscale's SIMD rows may read a little past a plane's end
    pack(first_.data());
    // Slices must give what a whole-frame conversion gives (true of the unscaled converters, which
    // take the rows pairwise; not of a filtering scaler): checked on this frame at a middle row.
    if (coded_height_ < 16) return refuse(why, "frames of " + std::to_string(height_) + " rows are not read directly");
    if (!sws_ready()) return refuse(why, "libswscale cannot convert " + std::string(desc->name) + " to BGR");
    const size_t step = bgr_step();
    std::vector<unsigned char> whole(step * static_cast<size_t>(coded_height_));
    bgr_rows(first_.data(), 0, coded_height_, whole.data(), step);
    // Two slices that meet at a middle row: a filtering scaler would take each for a frame's edge.
    const int a = row_alignment(), cut = std::max(2 * a, height_ / 2 / a * a);
    std::vector<unsigned char> sliced(step * 4 * static_cast<size_t>(a));
    bgr_rows(first_.data(), cut - 2 * a, 2 * a, sliced.data(), step);
    bgr_rows(first_.data(), cut, 2 * a, sliced.data() + 2 * static_cast<size_t>(a) * step, step);
    bool same = true;
    for (int r = 0; r < 4 * a && cut - 2 * a + r < height_ && same; ++r)  // the visible pixels
      same = std::memcmp(whole.data() + (cut - 2 * a + r) * step, sliced.data() + r * step, 3 * static_cast<size_t>(width_)) == 0;
    if (!same) return refuse(why, "pixel format " + std::string(desc->name) + " is not converted by rows");
    return true;
  }

  bool indexed_mp4() const {
    if (std::string(format_->iformat->name).find("mp4") == std::string::npos) return false;
    int videos = 0;
    for (unsigned k = 0; k < format_->nb_streams; ++k) {
      const AVStream* st = format_->streams[k];
      if (st->codecpar->codec_type != AVMEDIA_TYPE_VIDEO) continue;
      ++videos;
      if (st->nb_frames <= 0 || st->avg_frame_rate.num <= 0 || st->avg_frame_rate.den <= 0 ||
          st->codecpar->width <= 0 || st->codecpar->height <= 0 || st->codecpar->codec_id == AV_CODEC_ID_NONE)
        return false;
    }
    return videos == 1;
  }

  bool refuse_rewind(const std::string& reason) {
    error_ = reason;
    return false;
  }

  bool refuse(std::string& why, const std::string& reason) {
    why = reason;
    return false;
  }

  // The next frame into frame_; false at the end or on a read error (error_).
  bool decode() {
    while (true) {
      const int got = avcodec_receive_frame(codec_, frame_);
      if (got == 0) return true;
      if (got == AVERROR_EOF) return false;
      if (got != AVERROR(EAGAIN)) {
        error_ = "the decoder failed: " + av_message(got);
        return false;
      }
      if (flushed_) return false;
      const int read = av_read_frame(format_, packet_);
      if (read < 0) {
        if (read != AVERROR_EOF) error_ = "reading the file failed: " + av_message(read);
        avcodec_send_packet(codec_, nullptr);  // drain what the decoder holds
        flushed_ = true;
        continue;
      }
      if (packet_->stream_index == stream_) avcodec_send_packet(codec_, packet_);  // a damaged packet is skipped
      av_packet_unref(packet_);
    }
  }

  void pack(unsigned char* planes) const {
    for (int p = 0; p < planes_; ++p)
      av_image_copy_plane(planes + plane_offset_[p], static_cast<int>(plane_step_[p]), frame_->data[p],
                          frame_->linesize[p], static_cast<int>(plane_step_[p]), plane_rows_[p]);
  }

  bool sws_ready() {
    SwsContext* c = take_context();
    if (!c) return false;
    give_back(c);
    return true;
  }

  SwsContext* take_context() const {
    {
      std::lock_guard lock(mutex_);
      if (!free_.empty()) {
        SwsContext* c = free_.back();
        free_.pop_back();
        return c;
      }
    }
    SwsContext* c = sws_getContext(coded_width_, coded_height_, pixel_format_, coded_width_, coded_height_,
                                   AV_PIX_FMT_BGR24, SWS_BICUBIC, nullptr, nullptr, nullptr);
    if (c) {
      std::lock_guard lock(mutex_);
      contexts_.push_back(c);
    }
    return c;
  }
  void give_back(SwsContext* c) const {
    std::lock_guard lock(mutex_);
    free_.push_back(c);
  }

  AVFormatContext* format_ = nullptr;
  AVCodecContext* codec_ = nullptr;
  AVPacket* packet_ = nullptr;
  AVFrame* frame_ = nullptr;
  int stream_ = -1;
  bool flushed_ = false;
  std::string error_;
  double fps_ = 0;
  long frame_count_ = 0;
  int width_ = 0, height_ = 0, coded_width_ = 0, coded_height_ = 0;
  AVPixelFormat pixel_format_ = AV_PIX_FMT_NONE;
  int chroma_shift_ = 0, planes_ = 0;
  size_t plane_step_[4] = {}, plane_offset_[4] = {};
  int plane_rows_[4] = {};
  size_t frame_bytes_ = 0;
  int64_t first_pts_ = AV_NOPTS_VALUE;  // the first frame's time stamp, where rewind() seeks to
  std::vector<unsigned char> first_;
  mutable std::mutex mutex_;  // guards the conversion contexts (one per concurrent caller)
  mutable std::vector<SwsContext*> contexts_, free_;
};

class LibavModule final : public Module {
 public:
  std::unique_ptr<Video> open(const std::filesystem::path& file, std::string& why) const override {
    return LibavVideo::open(file, why);
  }
};
}  // namespace
}  // namespace cor::tracker::libav

extern "C" __attribute__((visibility("default"))) const cor::tracker::libav::Module* cor_video_libav_module() {
  av_log_set_level(AV_LOG_QUIET);  // errors are reported by the caller, naming the file
  static const cor::tracker::libav::LibavModule module;
  return &module;
}

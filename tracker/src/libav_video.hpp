#pragma once
// Video decoding straight through FFmpeg's libavformat/libavcodec (internal to the tracker). It lives in
// a module (cor_video_libav) loaded on first use, so that the program does not load FFmpeg's ~100
// libraries at every start (~100 ms per process here). The frames are kept as the decoder gives them
// (planar YUV: 1.5 bytes a pixel for 4:2:0, half of BGR) and converted to BGR rows only where they are
// read, by the same libswscale conversion as OpenCV's VideoCapture (SWS_BICUBIC to BGR24), so that
// the pixels are OpenCV's. Decoding uses FFmpeg's frame threads; the pixels do not depend on their number.
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

namespace cor::tracker::libav {

// One video stream, decoded forward.
class Video {
 public:
  virtual ~Video() = default;
  virtual int width() const = 0;
  virtual int height() const = 0;
  // As OpenCV's FFmpeg backend gives them (CAP_PROP_FPS, CAP_PROP_FRAME_COUNT): the container's frame
  // rate, and its frame count (else duration x rate, rounded).
  virtual double fps() const = 0;
  virtual long frame_count() const = 0;
  // Bytes of one frame's packed planes, and the row multiple that a slice of rows must start at.
  virtual size_t frame_bytes() const = 0;
  virtual int row_alignment() const = 0;
  virtual int coded_height() const = 0;
  // Decodes the next frame's planes into `planes` (frame_bytes()). False at the end of the stream; a
  // damaged stream ends early, and error() then says why.
  virtual bool next(unsigned char* planes) = 0;
  // Decodes the next frame without keeping it (false as next() is).
  virtual bool skip() = 0;
  // Back to the first frame (a seek to the stream's start, the decoder's buffers kept), so that next()
  // gives frame 0 again, as decoded the first time; false (and error()) when the file does not seek
  // back to that frame, and then the video is to be opened again.
  virtual bool rewind() = 0;
  virtual std::string error() const = 0;
  // Rows [first, first + count) of a frame's planes as BGR (3 bytes a pixel) into `count` rows of
  // `step` >= bgr_step() bytes at `bgr`, of which the first width() pixels are the frame's; `first` a
  // multiple of row_alignment(), the end too unless it is coded_height() (the decoder's frame may have
  // a few rows more than height()). Thread-safe.
  virtual size_t bgr_step() const = 0;
  virtual void bgr_rows(const unsigned char* planes, int first, int count, unsigned char* bgr, size_t step) const = 0;
};

// The module's one entry point.
class Module {
 public:
  virtual ~Module() = default;
  // The video, or null with `why` set when FFmpeg cannot open or decode it here, or when its frames
  // would not come out as OpenCV's (a rotation to apply, a pixel format that the row conversion does
  // not give exactly as a whole-frame conversion): the caller then uses OpenCV's VideoCapture.
  virtual std::unique_ptr<Video> open(const std::filesystem::path& file, std::string& why) const = 0;
};

// The module, loaded once per process; null (with `why`) when it is not built or cannot be loaded.
const Module* module(std::string& why);

}  // namespace cor::tracker::libav

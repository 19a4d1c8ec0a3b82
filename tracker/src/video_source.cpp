// Video files: FFmpeg's decoder directly (libav_video.hpp) when its module is there and gives the file's
// frames as OpenCV does, else OpenCV's VideoCapture. A capture decodes forward only, so random access
// is built from sequential decoding, a cache of the most recent frames (the tracker's decode-ahead
// workers ask for neighbouring frames slightly out of order) and verified seeks for jumps.
#include <cmath>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <thread>
#include <dlfcn.h>
#include <sys/mman.h>
#include <opencv2/videoio.hpp>  // property ids only

#include "cor/common/error.hpp"
#include "cor/common/image_io.hpp"
#include "cor/common/strings.hpp"
#include "camera_sources.hpp"
#include "libav_video.hpp"

namespace cor::tracker {
namespace fs = std::filesystem;


// Anonymous memory, asked for in transparent huge pages where the kernel allows them.
class HugePageArena {
 public:
  explicit HugePageArena(size_t bytes) : size_(bytes + kHuge) {
    void* p = mmap(nullptr, size_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw Error("cannot map " + std::to_string(size_ >> 20) + " MB for the decoded video");
    base_ = static_cast<unsigned char*>(p);
    aligned_ = reinterpret_cast<unsigned char*>((reinterpret_cast<uintptr_t>(base_) + kHuge - 1) & ~(kHuge - 1));
    madvise(aligned_, bytes, MADV_HUGEPAGE);  // advice only: without it the pages are small
  }
  ~HugePageArena() { munmap(base_, size_); }
  HugePageArena(const HugePageArena&) = delete;
  HugePageArena& operator=(const HugePageArena&) = delete;
  unsigned char* data() const { return aligned_; }

 private:
  static constexpr size_t kHuge = size_t{2} << 20;
  size_t size_;
  unsigned char* base_ = nullptr;
  unsigned char* aligned_ = nullptr;
};

namespace {
// cv::Mat memory in its own mapping, in transparent huge pages where the kernel allows them (first
// touching 4 KiB pages costs ~3 ms per MB on this VM, 2 MiB pages a tenth of that; and glibc gives a
// freed block of a frame's size back to the kernel, so each new frame-sized Mat is fresh memory).
class HugePageMatAllocator final : public cv::MatAllocator {
 public:
  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data0, size_t* step, cv::AccessFlag,
                         cv::UMatUsageFlags) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step) {
        if (data0 && step[i] != cv::Mat::AUTO_STEP) total = step[i];
        else step[i] = total;
      }
      total *= static_cast<size_t>(sizes[i]);
    }
    auto* u = new cv::UMatData(this);
    u->size = total;
    if (data0) {
      u->data = u->origdata = static_cast<uchar*>(data0);
      u->flags |= cv::UMatData::USER_ALLOCATED;
      return u;
    }
    void* p = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) {
      delete u;
      throw Error("cannot map " + std::to_string(total >> 20) + " MB for a decoded video frame");
    }
    madvise(p, total, MADV_HUGEPAGE);
    u->data = u->origdata = static_cast<uchar*>(p);
    return u;
  }
  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override { return u != nullptr; }
  void deallocate(cv::UMatData* u) const override {
    if (!u) return;
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) munmap(u->origdata, u->size);
    delete u;
  }
};

const cv::MatAllocator* huge_page_mats() {
  static const HugePageMatAllocator allocator;  // stateless; outlives every Mat it allocates
  return &allocator;
}
}  // namespace

namespace libav {
namespace {
const Module* load_module(std::string& why) {
#ifdef COR_VIDEO_LIBAV_MODULE
  // Where the build put it, else beside the program.
  std::vector<fs::path> places{COR_VIDEO_LIBAV_MODULE};
  std::error_code ec;
  const fs::path program = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) places.push_back(program.parent_path() / fs::path(COR_VIDEO_LIBAV_MODULE).filename());
  for (const fs::path& place : places) {
    void* handle = ::dlopen(place.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      why += std::string(why.empty() ? "" : "; ") + ::dlerror();
      continue;
    }
    using Entry = const Module* (*)();
    if (auto entry = reinterpret_cast<Entry>(::dlsym(handle, "cor_video_libav_module"))) return entry();
    why += "; " + place.string() + ": no module entry";
  }
  return nullptr;
#else
  why = "built without FFmpeg's libraries";
  return nullptr;
#endif
}
}  // namespace

const Module* module(std::string& why) {
  static std::string failure;
  static const Module* const loaded = load_module(failure);  // once per process, as the dynamic linker's state
  if (!loaded) why = failure;
  return loaded;
}
}  // namespace libav

namespace {
constexpr size_t kCacheFrames = 16;


// FFmpeg alone when it is there: it reads every common container, and asking all backends (CAP_ANY)
// would let GStreamer and the image-sequence reader print errors on a file that is not a video, or
// take "frame_%03d.png"-like names as patterns.
std::unique_ptr<image_io::Video> open_capture(const fs::path& file) {
  image_io::OpenedVideo opened;
  try {
    opened = image_io::open_video(file);
  } catch (const cv::Exception& e) {
    throw Error(file.string() + ": cannot open as a video: " + e.what());
  }
  if (opened.video) return std::move(opened.video);
  throw Error(file.string() + ": cannot open as a video (" +
              (opened.backend_tried == "FFmpeg" ? std::string("FFmpeg") : std::string("no OpenCV video backend")) +
              " does not read it)");
}

// Counts frames by decoding when the container does not say how many it holds.
size_t count_frames(image_io::Video& capture) {
  size_t n = 0;
  while (capture.grab()) ++n;
  return n;
}
}  // namespace

struct VideoSource::Decoder {
  fs::path file;
  std::unique_ptr<image_io::Video> capture;
  size_t next = 0;  // the index the capture decodes next
  std::deque<std::pair<size_t, cv::Mat>> recent;

  const cv::Mat* cached(size_t i) const {
    for (const auto& [index, frame] : recent)
      if (index == i) return &frame;
    return nullptr;
  }

  void reopen() {
    capture = open_capture(file);
    next = 0;
  }

  // Positions the capture at frame i: forward by decoding when the jump is short (the skipped frames
  // are cached: a worker will ask for them), else by a seek that must land exactly, else from the start.
  void position(size_t i) {
    if (i >= next && i - next <= kCacheFrames) return;
    const bool seeked = capture->set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(i)) &&
                        std::llround(capture->get(cv::CAP_PROP_POS_FRAMES)) == static_cast<long long>(i);
    if (seeked) {
      next = i;
      return;
    }
    reopen();
    while (next + kCacheFrames < i && capture->grab()) ++next;
  }

  void remember(size_t index, cv::Mat frame) {
    recent.emplace_back(index, std::move(frame));
    if (recent.size() > kCacheFrames) recent.pop_front();
  }

  cv::Mat read(size_t i, const std::string& what) {
    if (const cv::Mat* hit = cached(i)) return hit->clone();
    position(i);
    while (next <= i) {
      cv::Mat decoded;
      if (!capture->read(decoded)) throw Error(what + ": cannot be decoded (the video ends early or is damaged)");
      if (decoded.empty()) throw Error(what + ": cannot be decoded (the video ends early or is damaged)");
      remember(next++, std::move(decoded));
    }
    return recent.back().second.clone();
  }
};

// A streamed video: where its decoder is, the frames kept (read before the first jump back), the last
// frame decoded and a few reused buffers, all in one arena of huge pages (a buffer is free when only the
// pool holds it).
struct VideoSource::Stream {
  static constexpr size_t kPool = 4;
  using Buffer = std::shared_ptr<unsigned char>;

  explicit Stream(size_t frame_bytes)
      : bytes((frame_bytes + 64 + 4095) / 4096 * 4096),  // libswscale's SIMD rows may read past a plane's end
        arena((kKeptFrames + kPool) * bytes) {
    for (size_t k = 0; k < kPool; ++k) pool.push_back(slot(kKeptFrames + k));
  }
  Buffer slot(size_t k) { return Buffer(arena.data() + k * bytes, [](unsigned char*) {}); }  // the arena owns it
  Buffer free_buffer() {
    for (const Buffer& b : pool)
      if (b.use_count() == 1) return b;
    return Buffer(new unsigned char[bytes], std::default_delete<unsigned char[]>());  // every one is held: rare
  }

  size_t bytes;
  HugePageArena arena;
  std::mutex mutex;        // guards what follows and the decoder
  size_t next = 0;         // the frame the decoder gives next
  bool collecting = true;  // until the first jump back the frames read are kept
  std::map<size_t, Buffer> kept;
  Buffer last;
  size_t last_index = static_cast<size_t>(-1);
  std::vector<Buffer> pool;
  std::string failure;  // why the video could not be decoded to its end
  size_t end = static_cast<size_t>(-1);  // the first frame that could not be decoded
};

VideoSource::VideoSource(const fs::path& file, size_t in_memory_bytes)
    : file_(file), in_memory_bytes_(in_memory_bytes), decoder_(std::make_unique<Decoder>()) {
  decoder_->file = file;
  std::string why;
  if (const libav::Module* m = libav::module(why)) direct_ = m->open(file, why);
  if (direct_ && direct_->frame_count() > 0) {
    backend_ = "FFmpeg (libavcodec, read directly)";
    const double rate = direct_->fps();
    if (rate > 0 && std::isfinite(rate)) fps_ = rate;
    frames_ = static_cast<size_t>(direct_->frame_count());
    colour_ = true;  // converted to BGR, as OpenCV does with every video
    return;
  }
  direct_.reset();
  direct_failure_ = why;
  decoder_->reopen();
  image_io::Video& capture = *decoder_->capture;
  backend_ = capture.backend();
  const double rate = capture.get(cv::CAP_PROP_FPS);
  if (rate > 0 && std::isfinite(rate)) fps_ = rate;
  const double count = capture.get(cv::CAP_PROP_FRAME_COUNT);
  if (count >= 1 && std::isfinite(count)) {
    frames_ = static_cast<size_t>(std::llround(count));
  } else {
    frames_ = count_frames(capture);
    decoder_->reopen();
  }
  if (frames_ == 0) throw Error(file.string() + ": the video has no frames");
  colour_ = read_native(0).channels() >= 3;  // a file the backend opens but cannot decode is refused here
}

VideoSource::~VideoSource() {
  stop_decoding_ = true;
  if (decoding_.joinable()) decoding_.join();
}

void VideoSource::preload(const std::function<void(size_t, size_t)>& progress) {
  if (preloaded_) return;
  std::lock_guard lock(mutex_);
  if (direct_ && direct_->frame_bytes() * frames_ <= in_memory_bytes_) {
    preload_direct(progress);
    return;
  }
  if (direct_) {
    // Streamed: checked here that the decoder goes back to the first frame, as a jump back needs.
    if (direct_->rewind()) {
      stream_ = std::make_unique<Stream>(direct_->frame_bytes());
      return;
    }
    direct_failure_ = "streamed, but it does not seek back to its start: " + direct_->error();
    direct_.reset();
    decoder_->reopen();
  }
  const cv::Mat first = decoder_->read(0, describe(0));
  const size_t bytes = first.total() * first.elemSize() * frames_;
  if (bytes > in_memory_bytes_) return;
  decoder_->reopen();
  // One arena in huge pages: first touching fresh memory is the dearest part of a preload on virtual
  // machines (~8 ms per MB in 4 KiB pages here, a third of that in 2 MiB pages).
  auto arena = std::make_shared<HugePageArena>(bytes);
  const size_t frame_bytes = first.total() * first.elemSize();
  std::vector<cv::Mat> frames(frames_);
  for (size_t i = 0; i < frames_; ++i) {
    cv::Mat decoded(first.size(), first.type(), arena->data() + i * frame_bytes);
    if (!decoder_->capture->read(decoded) || decoded.empty()) {
      // A damaged or short video: what was decoded stays in the small cache's hands.
      decoder_->reopen();
      return;
    }
    frames[i] = std::move(decoded);
    if (progress && (i % 16 == 0 || i + 1 == frames_)) progress(i + 1, frames_);
  }
  decoder_->reopen();
  frames_in_memory_ = std::move(frames);
  arena_ = std::move(arena);
  preloaded_ = true;
}

// The planes of every frame, 1.5 bytes a pixel for 4:2:0 video, in one arena; BGR is made where it is
// read. A video over the budget is decoded as it is read (through OpenCV's VideoCapture, which seeks).
// The decoding runs on its own thread (FFmpeg's frame threads under it), and a read of a frame not
// decoded yet waits for it: what reads frames spread over the recording first (the channel choice,
// the reference) works on the early ones while the later ones are decoded.
void VideoSource::preload_direct(const std::function<void(size_t, size_t)>& progress) {
  const size_t frame_bytes = direct_->frame_bytes();
  arena_ = std::make_shared<HugePageArena>(frame_bytes * frames_);  // >= 4 KiB spare at its end for SIMD reads
  preloaded_ = true;
  decoding_ = std::thread([this, frame_bytes, progress] {
    size_t decoded = 0;
    std::string failure;
    while (decoded < frames_ && !stop_decoding_.load(std::memory_order_relaxed)) {
      if (!direct_->next(arena_->data() + decoded * frame_bytes)) {
        failure = direct_->error();
        break;
      }
      ++decoded;
      std::lock_guard lock(decoded_mutex_);  // progress is called here, so that it is done when a reader wakes
      direct_frames_.store(decoded, std::memory_order_release);
      if (progress && (decoded % 16 == 0 || decoded == frames_)) progress(decoded, frames_);
      decoded_changed_.notify_all();
    }
    std::lock_guard lock(decoded_mutex_);
    if (decoded < frames_) direct_failure_ = failure;  // a damaged or truncated video: the rest are unreadable
    decoding_done_ = true;
    decoded_changed_.notify_all();
  });
}

const unsigned char* VideoSource::direct_planes(size_t i) const {
  if (i >= frames_) throw Error(describe(i) + ": no such frame (the video has " + std::to_string(frames_) + ")");
  if (i >= direct_frames_.load(std::memory_order_acquire)) {
    std::unique_lock lock(decoded_mutex_);
    decoded_changed_.wait(lock, [&] { return decoding_done_ || i < direct_frames_.load(std::memory_order_acquire); });
    if (i >= direct_frames_.load(std::memory_order_acquire))
      throw Error(describe(i) + ": cannot be decoded (the video ends early or is damaged" +
                  (direct_failure_.empty() ? std::string(")") : ": " + direct_failure_ + ")"));
  }
  return arena_->data() + i * direct_->frame_bytes();
}

std::shared_ptr<const unsigned char> VideoSource::planes_of(size_t i) const {
  if (stream_) return stream_planes(i);
  return std::shared_ptr<const unsigned char>(direct_planes(i), [](const unsigned char*) {});  // the arena's
}

// Frame i of a streamed video: kept, the last decoded, or decoded forward to it (from the start again
// when it is behind the decoder).
std::shared_ptr<const unsigned char> VideoSource::stream_planes(size_t i) const {
  if (i >= frames_) throw Error(describe(i) + ": no such frame (the video has " + std::to_string(frames_) + ")");
  Stream& s = *stream_;
  std::lock_guard lock(s.mutex);
  if (const auto kept = s.kept.find(i); kept != s.kept.end()) return kept->second;
  if (s.last && s.last_index == i) return s.last;
  auto unreadable = [&]() {
    return Error(describe(i) + ": cannot be decoded (the video ends early or is damaged" +
                 (s.failure.empty() ? std::string(")") : ": " + s.failure + ")"));
  };
  if (i >= s.end) throw unreadable();  // known: not decoded again
  auto fail = [&]() -> std::shared_ptr<const unsigned char> {
    s.failure = direct_->error();
    s.end = std::min(s.end, s.next);  // the frames from here on are not decoded again
    s.next = frames_;                 // the next read goes back to the start
    s.last.reset();
    throw unreadable();
  };
  if (i < s.next) {
    s.collecting = false;
    s.last.reset();
    s.next = 0;
    if (!direct_->rewind()) return fail();
  }
  for (; s.next < i; ++s.next)
    if (!direct_->skip()) return fail();
  const bool keep = s.collecting && s.kept.size() < kKeptFrames;
  Stream::Buffer buffer = keep ? s.slot(s.kept.size()) : s.free_buffer();
  if (!direct_->next(buffer.get())) return fail();
  ++s.next;
  s.last = buffer;
  s.last_index = i;
  if (keep) s.kept.emplace(i, buffer);
  return buffer;
}

cv::Mat VideoSource::read_native(size_t i) const {
  if (i >= frames_) throw Error(describe(i) + ": no such frame (the video has " + std::to_string(frames_) + ")");
  if ((preloaded_ || stream_) && direct_) {
    cv::Mat bgr = bgr_buffer();
    direct_->bgr_rows(planes_of(i).get(), 0, direct_->coded_height(), bgr.data, bgr.step);
    return bgr(cv::Rect(0, 0, direct_->width(), direct_->height()));
  }
  if (preloaded_) return frames_in_memory_[i];  // shared: callers convert, they do not write
  std::lock_guard lock(mutex_);
  if (!decoder_->capture) decoder_->reopen();
  return decoder_->read(i, describe(i));
}

cv::Mat VideoSource::read(size_t i) const {
  cv::Mat frame = single_channel(read_native(i), describe(i));
  return preloaded_ && !direct_ && frame.data == frames_in_memory_[i].data ? frame.clone() : frame;
}

bool VideoSource::read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const {
  if (stream_) return read_direct_rows(i, bands, frame);
  if (!preloaded_) {
    frame = read(i);
    return true;
  }
  if (direct_) return read_direct_rows(i, bands, frame);
  if (i >= frames_) throw Error(describe(i) + ": no such frame (the video has " + std::to_string(frames_) + ")");
  const cv::Mat& native = frames_in_memory_[i];
  if (native.channels() == 1) {
    frame = native;  // shared, read only: the tracker does not write its frames
    return true;
  }
  // Only the rows asked for go through the channel mix: a search window is a tenth of the frame.
  frame.create(native.size(), CV_8U);
  for (const cv::Range& band : bands) {
    const cv::Range rows(std::max(0, band.start), std::min(native.rows, band.end));
    if (rows.start >= rows.end) continue;
    single_channel(native.rowRange(rows), describe(i)).copyTo(frame.rowRange(rows));
  }
  return bands.size() == 1 && bands[0].start <= 0 && bands[0].end >= native.rows;
}

// A BGR image of the coded frame, one of a few kept for reuse: one that no caller holds any more (its
// only reference is the list's) is handed out again.
cv::Mat VideoSource::bgr_buffer() const {
  std::lock_guard lock(buffers_mutex_);
  for (const cv::Mat& m : bgr_buffers_)
    if (m.u->refcount == 1) return m;
  cv::Mat m;
  m.allocator = const_cast<cv::MatAllocator*>(huge_page_mats());
  m.create(direct_->coded_height(), static_cast<int>(direct_->bgr_step() / 3), CV_8UC3);
  if (bgr_buffers_.size() < 4) bgr_buffers_.push_back(m);
  return m;
}

// Only the rows asked for (widened to the chroma's row pairs) are converted to BGR and through the mix.
bool VideoSource::read_direct_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const {
  const std::shared_ptr<const unsigned char> held = planes_of(i);
  const unsigned char* planes = held.get();
  const int rows = direct_->height(), align = direct_->row_alignment();
  frame.create(rows, direct_->width(), CV_8U);
  const cv::Mat bgr = bgr_buffer();
  bool whole = false;
  for (const cv::Range& band : bands) {
    const int first = std::max(0, band.start) / align * align;
    const int end = std::min(rows, band.end);
    if (first >= end) continue;
    const int count = std::min(direct_->coded_height(), (end + align - 1) / align * align) - first;
    const int visible = std::min(rows, first + count) - first;
    direct_->bgr_rows(planes, first, count, bgr.data, bgr.step);
    cv::Mat rows_out = frame.rowRange(first, first + visible);
    single_channel_to(bgr(cv::Rect(0, 0, direct_->width(), visible)), describe(i), rows_out);
    whole = whole || (first == 0 && first + visible >= rows);
  }
  return whole;
}

std::string VideoSource::describe(size_t i) const { return file_.string() + " frame " + std::to_string(i); }

std::vector<std::pair<std::string, std::string>> VideoSource::metadata() const {
  std::vector<std::pair<std::string, std::string>> m = {
      {"format", "video"}, {"file", file_.string()}, {"backend", backend_}, {"frames", std::to_string(frames_)}};
  if (!direct_ && !direct_failure_.empty()) m.emplace_back("ffmpeg_direct", "not used: " + direct_failure_);
  if (direct_ && preloaded_) {
    std::lock_guard lock(decoded_mutex_);
    if (decoding_done_ && !direct_failure_.empty()) m.emplace_back("decoding_ended_early", direct_failure_);
  }
  if (stream_) {
    m.emplace_back("decoded", "streamed (decoded as read, not kept whole)");
    std::lock_guard lock(stream_->mutex);
    if (!stream_->failure.empty()) m.emplace_back("decoding_ended_early", stream_->failure);
  }
  if (fps_) m.emplace_back("container_fps", format_double(*fps_));
  return m;
}

}  // namespace cor::tracker

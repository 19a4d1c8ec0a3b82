#include "cor/tracker/track.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>  // flags only
#include <span>
#include <thread>

#include "cor/common/error.hpp"
#include "cor/common/image_io.hpp"
#include "cor/common/strings.hpp"
#include "channel.hpp"
#include "frame_range.hpp"
#include "ghost.hpp"
#include "orientation.hpp"
#include "lens.hpp"
#include "lens_estimate.hpp"
#include "median.hpp"
#include "reference.hpp"

namespace cor::tracker {

TrackOptions TrackOptions::thesis_mode(TrackOptions base) {
  base.detect.mode = DetectionMode::thesis;
  base.detect.fill_holes = false;
  base.detect.compensate_flicker = false;
  base.velocity = VelocityMethod::finite_difference;
  base.search_window = false;
  return base;
}

namespace {

// Decodes frames ahead of the detection on worker threads, in a ring of `depth` slots, so that
// decoding (the slow part for PNG/TIFF) overlaps with processing. Frames are taken in order.
class FramePrefetcher {
 public:
  struct Item {
    cv::Mat image;
    std::string error;
  };

  FramePrefetcher(const FrameSource& source, size_t depth, int threads)
      : source_(source), slots_(std::max<size_t>(depth, 1)) {
    for (int t = 0; t < threads; ++t) workers_.emplace_back([this] { work(); });
  }
  ~FramePrefetcher() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    for (auto& w : workers_) w.join();
  }

  Item take(size_t i) {
    if (workers_.empty()) return decode(i);
    std::unique_lock lock(mutex_);
    Slot& slot = slots_[i % slots_.size()];
    changed_.wait(lock, [&] { return slot.ready && slot.index == i; });
    Item item = std::move(slot.item);
    slot.ready = false;
    consumed_ = i + 1;
    changed_.notify_all();
    return item;
  }

 private:
  struct Slot {
    size_t index = 0;
    bool ready = false;
    Item item;
  };

  Item decode(size_t i) const {
    try {
      return {source_.read(i), {}};
    } catch (const std::exception& e) {
      return {cv::Mat(), e.what()};
    }
  }

  void work() {
    while (true) {
      size_t i;
      {
        std::unique_lock lock(mutex_);
        changed_.wait(lock, [&] { return stop_ || (next_ < source_.size() && next_ < consumed_ + slots_.size()); });
        if (stop_) return;
        i = next_++;
      }
      Item item = decode(i);
      {
        std::lock_guard lock(mutex_);
        Slot& slot = slots_[i % slots_.size()];
        slot.index = i;
        slot.item = std::move(item);
        slot.ready = true;
      }
      changed_.notify_all();
    }
  }

  const FrameSource& source_;
  std::vector<Slot> slots_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable changed_;
  size_t next_ = 0, consumed_ = 0;
  bool stop_ = false;
};

// The window to search in the next frame: around the position extrapolated from the last two
// detections, wide enough for a reversal at a bounce; after a single detection, around it, two
// diameters wider on each side (a drop moves far less than that between frames).
struct WindowPredictor {
  std::optional<Detection> last, before_last;
  std::deque<double> areas;  // of the last few detections whole in view

  void observe(const Detection& d) {
    if (!d.found) return;
    before_last = last;
    last = d;
    if (!(d.flags & kTouchesBorder)) areas.push_back(d.area_px);
    if (areas.size() > 9) areas.pop_front();
  }
  // The median area of the last few detections: the particle's, even when one of them was not.
  std::optional<double> typical_area() const {
    if (areas.size() < 3) return std::nullopt;
    return median_of(std::vector<double>(areas.begin(), areas.end()));
  }
  std::optional<std::pair<cv::Rect, cv::Point2d>> predict(double t, double fps) const {
    if (!last) return std::nullopt;
    const double dt = t - last->t_s;
    if (dt > 3.0 / fps) return std::nullopt;
    double vx = 0, vy = 0, margin = 12;
    if (before_last && last->t_s > before_last->t_s) {
      const double dt_prev = last->t_s - before_last->t_s;
      vx = (last->x_px - before_last->x_px) / dt_prev, vy = (last->y_px - before_last->y_px) / dt_prev;
    } else {
      margin += 2 * last->diameter_px;
    }
    cv::Point2d centre(last->x_px + vx * dt, last->y_px + vy * dt);
    // The blob's own reach: the particle's, or with its shadow merged (in grey, a shadow beside the ball
    // made a blob twice its size, which a window of the ball's size cut in every frame: 286 of 300 frames
    // were searched whole).
    double half_w = std::max(0.6 * last->diameter_px, last->reach_x_px + 2) + 2 * std::abs(vx) * dt + margin;
    double half_h = std::max(last->bottom_px - last->y_px, last->reach_y_px) + 2 * std::abs(vy) * dt + margin;
    cv::Rect box(static_cast<int>(centre.x - half_w), static_cast<int>(centre.y - half_h),
                 static_cast<int>(2 * half_w), static_cast<int>(2 * half_h));
    return std::make_pair(box, centre);
  }
};

std::optional<double> median_diameter(const std::vector<Detection>& dets) {
  std::vector<double> d;
  for (const auto& det : dets)
    if (det.usable()) d.push_back(det.diameter_px);
  return median_of(std::move(d));
}

// Gravity in px/s^2 from the flights' accelerations. Air drag makes a falling flight accelerate less
// and a rising one more (a = g - k v|v| in image coordinates, y down), so with flights of both
// directions g and k are fitted together; otherwise the flights' weighted mean is g.
void gravity_scale(const TrajectoryAnalysis& analysis, double g, ScaleEstimate& scale) {
  std::vector<double> accel, weight, drag_term;
  for (const auto& seg : analysis.segments) {
    if (!seg.fit || seg.fit->accel_fixed || seg.fit->points < 8) continue;
    double a = seg.fit->p[2], a_std = std::sqrt(seg.fit->cov(2, 2));
    if (!(a > 0) || !(a_std > 0)) continue;
    double v_abs_v = 0;
    const int samples = 21;
    for (int i = 0; i < samples; ++i) {
      double v = seg.fit->vy(seg.fit->t_first + (seg.fit->t_last - seg.fit->t_first) * i / (samples - 1));
      v_abs_v += v * std::abs(v) / samples;
    }
    accel.push_back(a);
    weight.push_back(1 / (a_std * a_std));
    drag_term.push_back(v_abs_v);
  }
  // Short flights (a low frame rate) have no acceleration of their own: the bounce fits' shared ones.
  if (accel.empty())
    for (const auto& b : analysis.bounces)
      if (b.measured && b.accel_shared && b.accel_px_s2 > 0 && b.accel_std_px_s2 > 0) {
        accel.push_back(b.accel_px_s2);
        weight.push_back(1 / (b.accel_std_px_s2 * b.accel_std_px_s2));
        drag_term.push_back(0);
      }
  if (accel.empty()) return;
  const bool both_directions = *std::min_element(drag_term.begin(), drag_term.end()) < 0 &&
                               *std::max_element(drag_term.begin(), drag_term.end()) > 0;
  double g_px = 0, g_px_var = 0;
  if (both_directions && accel.size() >= 2) {
    Eigen::Matrix2d normal = Eigen::Matrix2d::Zero();
    Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < accel.size(); ++i) {
      Eigen::Vector2d row(1.0, -drag_term[i]);
      normal += weight[i] * row * row.transpose();
      rhs += weight[i] * row * accel[i];
    }
    Eigen::Matrix2d cov = normal.inverse();
    g_px = (cov * rhs)[0];
    g_px_var = cov(0, 0);
  } else {
    double sw = 0;
    for (size_t i = 0; i < accel.size(); ++i) sw += weight[i], g_px += weight[i] * accel[i];
    g_px /= sw;
    g_px_var = 1 / sw;
  }
  if (!(g_px > 0)) return;
  scale.gravity_mm_per_px = g / g_px * 1000;
  scale.gravity_std_mm_per_px = *scale.gravity_mm_per_px * std::sqrt(g_px_var) / g_px;
}

ScaleEstimate choose_scale(const TrackOptions& options, std::optional<double> diameter_px) {
  ScaleEstimate scale;
  scale.given_mm_per_px = options.mm_per_px;
  if (options.diameter_mm && diameter_px && *diameter_px > 0)
    scale.diameter_mm_per_px = *options.diameter_mm / *diameter_px;
  return scale;
}

void settle_scale(ScaleEstimate& scale, ScaleFrom from) {
  auto use = [&](const std::optional<double>& value, const char* name) {
    if (!value) return false;
    scale.used_mm_per_px = *value;
    scale.used_from = name;
    return true;
  };
  switch (from) {
    case ScaleFrom::given:
      if (!use(scale.given_mm_per_px, "given")) throw SettingError("scale_from", "given needs the scale (mm_per_px)");
      return;
    case ScaleFrom::diameter:
      if (!use(scale.diameter_mm_per_px, "diameter"))
        throw SettingError("scale_from", "diameter needs the particle's diameter (diameter_mm) and a measured particle");
      return;
    case ScaleFrom::gravity:
      if (!use(scale.gravity_mm_per_px, "gravity"))
        throw Error("scale from gravity: no free flight long enough to measure gravity");
      return;
    case ScaleFrom::automatic: {
      // A blob's diameter is biased by the lighting (front light darkens the limb: a few percent), the
      // fitted curvature of long flights is not: gravity comes first when it is known to 0.3%.
      const bool gravity_precise = scale.gravity_mm_per_px && scale.gravity_std_mm_per_px &&
                                   *scale.gravity_std_mm_per_px < 0.003 * *scale.gravity_mm_per_px;
      if (use(scale.given_mm_per_px, "given") || (gravity_precise && use(scale.gravity_mm_per_px, "gravity")) ||
          use(scale.diameter_mm_per_px, "diameter") || use(scale.gravity_mm_per_px, "gravity"))
        return;
    }
      scale.used_mm_per_px = 0;
      scale.used_from = "none";
  }
}

Bounce to_si(const BounceMeasurement& m, double mm_per_px) {
  const double k = mm_per_px > 0 ? mm_per_px / 1000 : 1.0;  // px/s when no scale is known
  Bounce b;
  b.index = m.index;
  b.measured = m.measured;
  b.flags = m.flags;
  b.t_impact_s = m.t_impact_s;
  b.contact_duration_s = m.contact_duration_s;
  b.contact_gap_s = m.contact_gap_s;
  b.contact_note = m.contact_note;
  b.max_approach_m = m.max_approach_px * k;
  b.peak_decel_mps2 = m.peak_decel_px_s2 * k;
  const double nan = std::nan("");
  b.v_impact_mps = m.measured ? m.v_impact_px_s * k : nan;
  b.v_rebound_mps = m.measured ? m.v_rebound_px_s * k : nan;
  b.v_impact_std_mps = m.measured ? m.v_impact_std_px_s * k : nan;
  b.v_rebound_std_mps = m.measured ? m.v_rebound_std_px_s * k : nan;
  b.cor = m.measured ? m.cor : nan;
  b.cor_std = m.measured ? m.cor_std : nan;
  b.vx_impact_mps = m.measured ? m.vx_impact_px_s * k : nan;
  b.vx_rebound_mps = m.measured ? m.vx_rebound_px_s * k : nan;
  b.impact_angle_deg = m.measured ? std::atan2(std::abs(m.vx_impact_px_s), m.v_impact_px_s) * 180 / M_PI : nan;
  b.rebound_angle_deg = m.measured ? std::atan2(std::abs(m.vx_rebound_px_s), m.v_rebound_px_s) * 180 / M_PI : nan;
  b.frames_before = m.frames_before;
  b.frames_after = m.frames_after;
  b.contact_y_px = m.measured ? m.contact_y_px : nan;
  b.contact_y_std_px = m.measured ? m.contact_y_std_px : nan;
  return b;
}


// Frames for one worker: the rows a search needs, or the whole frame, decoded into one buffer that is
// reused from frame to frame. A stream (video) comes through a prefetcher that decodes it in order.
class FrameReader {
 public:
  FrameReader(const FrameSource& source, cv::Size size, FramePrefetcher* stream)
      : source_(source), size_(size), stream_(stream) {}

  const cv::Mat& rows(size_t i, std::span<const cv::Range> bands) {
    if (stream_) return whole(i);
    whole_ = source_.read_rows(i, bands, frame_);
    index_ = i;
    return checked(i);
  }
  const cv::Mat& whole(size_t i) {
    if (index_ == i && whole_) return checked(i);
    if (stream_) {
      auto item = stream_->take(i);
      if (!item.error.empty()) throw Error(item.error);
      frame_ = std::move(item.image);
    } else {
      const cv::Range all(0, size_.height);
      source_.read_rows(i, std::span(&all, 1), frame_);
    }
    index_ = i, whole_ = true;
    return checked(i);
  }

 private:
  const cv::Mat& checked(size_t i) const {
    if (frame_.size() != size_)
      throw Error(source_.describe(i) + ": frame size " + std::to_string(frame_.cols) + "x" +
                  std::to_string(frame_.rows) + " differs from the reference's " + std::to_string(size_.width) +
                  "x" + std::to_string(size_.height));
    return frame_;
  }

  const FrameSource& source_;
  cv::Size size_;
  FramePrefetcher* stream_;
  cv::Mat frame_;
  size_t index_ = static_cast<size_t>(-1);
  bool whole_ = false;
};

struct TrackedFrames {
  std::vector<Detection> detections;
  std::vector<std::string> errors;  // per frame: why it could not be read, or empty
  size_t full_frame_searches = 0;
};

// Frames [begin, end) in order: a search around the position predicted from the last two detections,
// the whole frame when there is no prediction or the window was not enough.
size_t track_run(const Detector& detector, FrameReader& reader, const FrameSource& source, const TrackOptions& options,
                 double fps, size_t begin, size_t end, TrackedFrames& out, std::atomic<size_t>& done,
                 WindowPredictor predictor = {}) {
  size_t full_searches = 0;
  for (size_t i = begin; i < end; ++i) {
    Detection d;
    const long number = source.frame_number(i);
    try {
      auto prediction = options.search_window ? predictor.predict(number / fps, fps) : std::nullopt;
      const std::optional<double> area = predictor.typical_area();
      if (prediction) d = detector.detect(reader.rows(i, detector.rows_needed(prediction->first)), prediction->first,
                                          prediction->second, area);
      // A blob of another size than the track's in the window (a shadow, when a bounce put the particle
      // outside a window extrapolated from two frames on either side of the contact) is not taken.
      const bool other_size = d.found && area && (d.area_px < *area / 3 || d.area_px > 3 * *area);
      if (!prediction || !d.found || d.cut_by_window || other_size) {
        d = detector.detect(reader.whole(i), std::nullopt,
                            prediction ? std::optional(prediction->second) : std::nullopt, area);
        ++full_searches;
      }
    } catch (const Error& e) {
      d = Detection{};
      d.flags = kUnreadable;
      out.errors[i] = e.what();
    }
    d.frame = number;
    d.t_s = number / fps;
    predictor.observe(d);
    out.detections[i] = d;
    done.fetch_add(1, std::memory_order_relaxed);
  }
  return full_searches;
}

// Each run starts with a whole-frame search that knows nothing of the track: with a hand or a person in
// view it may take the largest blob for the particle. A run whose start does not continue the end of
// the run before (another size, or far from where that run's motion leads) is tracked again, in order,
// from that run's last detections. The runs before decide, so the results still do not depend on the
// thread count.
size_t relink_runs(const Detector& detector, const FrameSource& source, const TrackOptions& options, double fps,
                   size_t run_frames, TrackedFrames& out) {
  size_t searches = 0;
  std::atomic<size_t> ignored{0};
  FrameReader reader(source, detector.background().size(), nullptr);
  for (size_t begin = run_frames; begin < out.detections.size(); begin += run_frames) {
    WindowPredictor before;
    for (size_t i = begin - std::min(begin, size_t{16}); i < begin; ++i) before.observe(out.detections[i]);
    const auto first = std::find_if(out.detections.begin() + static_cast<long>(begin), out.detections.end(),
                                    [](const Detection& d) { return d.found; });
    if (!before.last || first == out.detections.end()) continue;
    const auto prediction = before.predict(first->t_s, fps);
    const auto area = before.typical_area();
    const bool continues = prediction && area && first->area_px > *area / 3 && first->area_px < 3 * *area &&
                           cv::norm(cv::Point2d(first->x_px, first->y_px) - prediction->second) <
                               std::max(prediction->first.width, prediction->first.height);
    if (continues || !prediction) continue;
    const size_t end = std::min(out.detections.size(), begin + run_frames);
    searches += track_run(detector, reader, source, options, fps, begin, end, out, ignored, before);
  }
  return searches;
}

// All frames, in runs of kRunFrames tracked independently (each starts with a whole-frame search) by
// one worker per thread. The runs do not depend on the thread count, so neither do the results.
TrackedFrames track_frames(const FrameSource& source, const Detector& detector, const TrackOptions& options,
                           double fps) {
  constexpr size_t kRunFrames = 256;
  const size_t n = source.size();
  TrackedFrames out;
  out.detections.resize(n);
  out.errors.resize(n);
  const cv::Size size = detector.background().size();
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = source.random_access() ? std::min<int>(options.threads > 0 ? options.threads : cores,
                                                             static_cast<int>((n + kRunFrames - 1) / kRunFrames))
                                             : 1;
  std::atomic<size_t> next_run{0}, done{0}, full_searches{0};
  // A stream that decodes only what is read (a streamed video: in order, ahead on the decoder's threads)
  // is read by rows directly; others are decoded whole ahead of the tracking.
  std::unique_ptr<FramePrefetcher> stream;
  if (!source.random_access() && !source.reads_part_of_frames())
    stream = std::make_unique<FramePrefetcher>(source, 8, 1);
  std::mutex mutex;
  std::condition_variable finished;
  int running = threads;
  std::exception_ptr failure;
  auto work = [&] {
    try {
      FrameReader reader(source, size, stream.get());
      for (size_t run = next_run++; run * kRunFrames < n; run = next_run++)
        full_searches += track_run(detector, reader, source, options, fps, run * kRunFrames,
                                   std::min(n, (run + 1) * kRunFrames), out, done);
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!failure) failure = std::current_exception();
      next_run = n;  // the others stop after their current run
    }
    std::lock_guard lock(mutex);
    --running;
    finished.notify_all();
  };
  // A thread reports progress while the workers track.
  std::thread reporter;
  if (options.progress)
    reporter = std::thread([&] {
      std::unique_lock lock(mutex);
      while (!finished.wait_for(lock, std::chrono::milliseconds(100), [&] { return running == 0; })) {
        lock.unlock();
        options.progress(done.load(), n);
        lock.lock();
      }
    });
  // The workers run as OpenCV's parallel loop, so that OpenCV's own parallel loops inside them (its
  // connected components on a search window) run serially instead of handing each tiny image to a pool.
  cv::parallel_for_(cv::Range(0, threads), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) work();
  }, threads);
  if (reporter.joinable()) reporter.join();
  if (failure) std::rethrow_exception(failure);
  if (options.search_window) full_searches += relink_runs(detector, source, options, fps, kRunFrames, out);
  if (options.progress) options.progress(n, n);
  out.full_frame_searches = full_searches;
  return out;
}

// When the reference holds the particle where it is in many of the sampled frames (ghost.hpp), the
// frames are tracked again against a reference rebuilt from the frames in which it is elsewhere.
void retrack_without_ghost(const FrameSource& source, const TrackOptions& options, TrackResult& r, Detector& detector,
                           TrackedFrames& tracked) {
  std::vector<double> thresholds;
  for (const auto& d : tracked.detections)
    if (d.found) thresholds.push_back(d.threshold);
  if (thresholds.empty()) return;
  auto clean = reference_without_ghost(source, detector.background(), tracked.detections, options.median_frames,
                                       *median_of(thresholds));
  if (!clean) return;
  r.warnings.push_back("the particle is in the same place in " + format_sig(100 * clean->coverage, 2) +
                       "% of the frames sampled for the reference, which held it there (" +
                       std::to_string(clean->changed_px) + " px): the reference was rebuilt from the frames in "
                       "which the track puts it elsewhere, and the frames tracked again");
  detector = Detector(std::move(clean->image), options.detect, source.full_scale());
  r.plate_y_px = detector.plate_y();
  tracked = track_frames(source, detector, options, r.fps);
}

// How many bounces a result measured that a rebound can give (COR <= 1): the frames turned the wrong
// way give flights that are not ballistic about the rows and few such bounces.
size_t plausible_bounces(const TrackResult& r) {
  return std::count_if(r.bounces.begin(), r.bounces.end(), [](const Bounce& b) { return b.measured && b.cor <= 1; });
}

// Tracks the frames as stored, or turned by the given quarter turns; when the turn is automatic and the
// particle falls toward a side or the top of the frames as stored, tracks them again turned so that it
// falls down the rows, and keeps that when it measures more bounces (a check against a wrong turn).
TrackResult track_turned_to_fall_down(FrameSource& source, const TrackOptions& options);

// The lens distortion that the flights' curvature shows (lens_estimate.hpp), removed from the positions
// when significant; reported either way when it is measurable.
void correct_estimated_distortion(TrackResult& r, cv::Size image, const AnalysisOptions& analysis) {
  const DistortionEstimate e = estimate_radial_distortion(r.detections, image, analysis);
  if (e.points == 0) return;
  r.settings["estimated_distortion_k1"] = e.significant ? nlohmann::json(e.k1) : nlohmann::json(nullptr);
  if (!e.significant) return;
  LensOptions lens;
  lens.k1 = e.k1;
  undistort_detections(lens, image, r.detections);
  r.warnings.push_back("lens distortion estimated from the flights' curvature (none given): k1 " + format_sig(e.k1, 3) +
                       " +- " + format_sig(e.k1_std, 2) + " (focal length = image width), flights' residuals " +
                       format_sig(e.rms_before_px, 3) + " -> " + format_sig(e.rms_after_px, 3) +
                       " px; positions corrected (give --distortion-k1 0 to keep them)");
}

void add_scale_warnings(TrackResult& r) {
  const auto& s = r.scale;
  auto compare = [&](const std::optional<double>& a, const char* an, const std::optional<double>& b, const char* bn) {
    if (!a || !b) return;
    double rel = (*a - *b) / *b;
    if (std::abs(rel) > 0.02)
      r.warnings.push_back(std::string("the ") + an + " scale differs from the " + bn + " scale by " +
                           format_sig(100 * rel, 3) + "%");
  };
  compare(s.diameter_mm_per_px, "diameter", s.given_mm_per_px, "given");
  compare(s.gravity_mm_per_px, "gravity", s.given_mm_per_px ? s.given_mm_per_px : s.diameter_mm_per_px,
          s.given_mm_per_px ? "given" : "diameter");
}
}  // namespace

nlohmann::json settings_json(const TrackOptions& o, double fps) {
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
  const char* backgrounds[] = {"auto", "first_frame", "median", "rows", "file"};
  const char* scales[] = {"auto", "given", "diameter", "gravity"};
  return {{"fps", fps},
          {"mode", o.detect.mode == DetectionMode::thesis ? "thesis" : "subtract"},
          {"velocity", o.velocity == VelocityMethod::ballistic_fit ? "ballistic_fit" : "finite_difference"},
          {"background", backgrounds[static_cast<int>(o.background)]},
          {"median_frames", o.median_frames},
          {"background_file", o.background_file.string()},
          {"threshold", opt(o.detect.threshold)},
          {"min_area_px", o.detect.min_area_px},
          {"min_circularity", o.detect.min_circularity},
          {"fill_holes", o.detect.fill_holes},
          {"compensate_flicker", o.detect.compensate_flicker},
          {"plate_y_px", opt(o.detect.plate_y_px)},
          {"mm_per_px", opt(o.mm_per_px)},
          {"diameter_mm", opt(o.diameter_mm)},
          {"scale_from", scales[static_cast<int>(o.scale_from)]},
          {"accel", o.accel_fixed_to_g ? "g" : "free"},
          {"gravity_mps2", o.gravity_mps2},
          {"min_fit_points", o.min_fit_points},
          {"search_window", o.search_window},
          {"frames", o.frames ? nlohmann::json({o.frames->first, o.frames->second}) : nlohmann::json(nullptr)},
          {"roi", o.detect.roi ? nlohmann::json({o.detect.roi->x, o.detect.roi->y, o.detect.roi->width, o.detect.roi->height})
                               : nlohmann::json(nullptr)},
          {"distortion_k1", o.lens.k1},
          {"calibration_file", o.lens.calibration_file.string()},
          {"colour_channel", o.colour_channel ? "auto" : "grey"}};
}

namespace {
TrackResult track_turned_to_fall_down(FrameSource& source, const TrackOptions& options) {
  auto turned_result = [&](int turns) {
    const auto turned = turned_frames(source, &source, turns);
    TrackResult t = track(static_cast<const FrameSource&>(*turned), options);
    t.settings["quarter_turns_cw"] = turns;
    return t;
  };
  if (options.quarter_turns_cw && *options.quarter_turns_cw != 0) return turned_result(*options.quarter_turns_cw);
  TrackResult r = track(static_cast<const FrameSource&>(source), options);
  r.settings["quarter_turns_cw"] = 0;
  if (options.quarter_turns_cw) return r;
  const FallDirection fall = fall_direction(r.detections);
  if (!fall.known || fall.quarter_turns_cw == 0) return r;
  const std::string seen = "the particle falls " + fall.describe() + " in the frames as stored (" +
                           "fall " + format_sig(fall.angle_deg, 3) + " deg from the image's down; " +
                           std::to_string(fall.agreeing) + " of " + std::to_string(fall.windows) + " windows of its motion agree)";
  if (options.detect.roi || options.detect.plate_y_px || !options.lens.calibration_file.empty()) {
    r.warnings.insert(r.warnings.begin(), seen + ": the frames are not turned because a region, plate row or "
                      "calibration was given for them as stored; turn them (quarter_turns_cw) and give those for the turned frames");
    return r;
  }
  TrackResult t = turned_result(fall.quarter_turns_cw);
  if (plausible_bounces(t) <= plausible_bounces(r)) {
    r.warnings.insert(r.warnings.begin(), seen + ", but turned to fall down the rows they measure no more bounces: "
                      "tracked as stored");
    return r;
  }
  t.warnings.insert(t.warnings.begin(), seen + ": tracked turned " + std::to_string(90 * fall.quarter_turns_cw) +
                    " deg clockwise (positions are in the turned frames)");
  return t;
}

}  // namespace

TrackResult track(FrameSource& whole_source, const TrackOptions& options) {
  std::unique_ptr<FrameSource> range;
  if (options.frames) range = frame_range(whole_source, &whole_source, options.frames->first, options.frames->second);
  FrameSource& source = range ? *range : whole_source;
  source.preload(options.progress);  // a video decoded once, in order, instead of once per pass and seek
  const ChannelChoice channel = options.colour_channel ? choose_channel(source, options.median_frames) : ChannelChoice{};
  source.set_channel_mix(channel.mix);
  TrackOptions whole_range = options;
  whole_range.frames.reset();
  TrackResult r = track_turned_to_fall_down(source, whole_range);
  if (source.colour()) {
    r.settings["channel"] = channel.mix.describe();
    r.warnings.insert(r.warnings.begin(), "colour frames, tracked in " + channel.reason);
  }
  return r;
}

namespace {
TrackResult track_against_plate_line(const FrameSource& whole_source, const TrackOptions& options) {
  std::unique_ptr<FrameSource> range;
  if (options.frames) range = frame_range(whole_source, nullptr, options.frames->first, options.frames->second);
  const FrameSource& source = range ? *range : whole_source;
  const auto started = std::chrono::steady_clock::now();
  TrackResult r;
  r.source = source.description();
  if (options.fps) {
    r.fps = *options.fps;
  } else if (source.fps()) {
    r.fps = *source.fps();
  } else {
    throw SettingError("fps", source.description() + ": the frame rate is not known: give it");
  }
  if (!(r.fps > 0) || !std::isfinite(r.fps)) throw SettingError("fps", "must be > 0 (got " + format_sig(r.fps, 6) + ")");
  if (options.mm_per_px && !(*options.mm_per_px > 0)) throw SettingError("mm_per_px", "must be > 0");
  if (options.diameter_mm && !(*options.diameter_mm > 0)) throw SettingError("diameter_mm", "must be > 0");
  if (options.min_fit_points < 4) throw SettingError("min_fit_points", "must be at least 4");
  r.settings = settings_json(options, r.fps);

  Detector detector(build_background(source, options, r.warnings), options.detect, source.full_scale());
  r.plate_y_px = detector.plate_y();
  r.image_size = detector.background().size();
  if (!r.plate_y_px) r.warnings.push_back("no plate edge found in the reference frame: nothing masked");

  TrackedFrames tracked = track_frames(source, detector, options, r.fps);
  if (options.background == BackgroundKind::automatic || options.background == BackgroundKind::median)
    retrack_without_ghost(source, options, r, detector, tracked);
  undistort_detections(options.lens, detector.background().size(), tracked.detections);
  r.full_frame_searches = tracked.full_frame_searches;
  r.frames_read = tracked.detections.size();
  r.detections = std::move(tracked.detections);
  size_t unreadable = 0, second = 0;
  for (size_t i = 0; i < r.detections.size(); ++i) {
    second += (r.detections[i].flags & kSecondParticle) != 0;
    if (!tracked.errors[i].empty() && ++unreadable <= 10) r.warnings.push_back("skipped: " + tracked.errors[i]);
  }
  if (unreadable > 10) r.warnings.push_back(std::to_string(unreadable) + " frames skipped in all");
  if (second) r.warnings.push_back(std::to_string(second) + " frames show a second particle-sized blob; the one "
                                   "nearest the track was taken");
  if (std::none_of(r.detections.begin(), r.detections.end(), [](const Detection& d) { return d.found; }))
    throw Error(source.description() + ": no particle found in any of " + std::to_string(source.size()) +
                " frames (is the reference frame blank, and the particle darker or brighter than it?)");

  r.scale = choose_scale(options, median_diameter(r.detections));
  AnalysisOptions analysis;
  analysis.min_fit_points = options.min_fit_points;
  analysis.plate_y_px = r.plate_y_px;
  const cv::Size image = detector.background().size();
  analysis.principal_point_px = cv::Point2d(image.width / 2.0, image.height / 2.0);
  if (options.accel_fixed_to_g) {
    auto known = r.scale.given_mm_per_px ? r.scale.given_mm_per_px : r.scale.diameter_mm_per_px;
    if (!known) throw SettingError("accel_fixed_to_g", "needs the scale (mm_per_px or diameter_mm)");
    analysis.fixed_accel_px_s2 = options.gravity_mps2 / (*known / 1000);
  }
  std::vector<BounceMeasurement> measured;
  if (options.velocity == VelocityMethod::ballistic_fit) {
    if (options.estimate_distortion && !options.lens.active()) correct_estimated_distortion(r, image, analysis);
    r.analysis = analyse_trajectory(r.detections, analysis);
    measured = r.analysis.bounces;
    gravity_scale(r.analysis, options.gravity_mps2, r.scale);
  } else {
    measured = finite_difference_bounces(r.detections, analysis);
    r.analysis.diameter_px = median_diameter(r.detections);
  }
  r.warnings.insert(r.warnings.end(), r.analysis.warnings.begin(), r.analysis.warnings.end());
  settle_scale(r.scale, options.scale_from);
  if (r.scale.used_from == "none")
    r.warnings.push_back("no scale known: speeds are in px/s (give --mm-per-px or --diameter-mm)");
  add_scale_warnings(r);
  for (const auto& m : measured) r.bounces.push_back(to_si(m, r.scale.used_mm_per_px));
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return r;
}

// The row where the particle touches, when the plate line found is not it: a plate seen from above shows
// its far edge as the strongest horizontal edge, above where the particle touches its top surface. The
// detection stops at the plate line, so the particle's lower part is cut off there, and the lowest
// bounces, which never rise clear of it, are lost. The sign: the flights meet with the particle's centre
// beyond the line (impossible on the plate's surface). The touch row is then taken a radius below the
// deepest such meeting (the bounces differ in depth), and a little more for the fits' scatter.
std::optional<double> touch_row_below_plate_line(const TrackResult& r, const TrackOptions& options) {
  if (options.detect.plate_y_px || !r.plate_y_px || !r.analysis.diameter_px) return std::nullopt;
  // The fits' rows are image rows only without a perspective or lens correction (which move positions).
  const auto k1 = r.settings.find("estimated_distortion_k1");
  if (r.analysis.perspective.applied || options.lens.active() || (k1 != r.settings.end() && !k1->is_null()))
    return std::nullopt;
  size_t measured = 0, beyond = 0;
  double deepest = -1e300;
  for (const auto& b : r.analysis.bounces) {
    if (!b.measured) continue;
    ++measured;
    if (b.contact_y_px > *r.plate_y_px + 1) ++beyond, deepest = std::max(deepest, b.contact_y_px);
  }
  if (measured == 0 || beyond * 2 < measured) return std::nullopt;
  const double row = std::ceil(deepest + 0.5 * *r.analysis.diameter_px + 2);
  if (!(row < r.image_size.height)) return std::nullopt;
  return row;
}

// The first bounce that a second tracking measured more than three of their combined standard errors
// away from the first (the same frames: the two should agree far better than that), when any did.
std::optional<double> bounce_moved_beyond_its_errors(const TrackResult& first, const TrackResult& second) {
  for (const Bounce& a : first.bounces) {
    if (!a.measured) continue;
    for (const Bounce& b : second.bounces)
      if (b.measured && std::abs(b.t_impact_s - a.t_impact_s) < 1 / first.fps &&
          std::abs(b.cor - a.cor) > 3 * std::hypot(a.cor_std, b.cor_std))
        return a.t_impact_s;
  }
  return std::nullopt;
}
}  // namespace

TrackResult track(const FrameSource& source, const TrackOptions& options) {
  TrackResult r = track_against_plate_line(source, options);
  const auto touch_row = touch_row_below_plate_line(r, options);
  if (!touch_row) return r;
  TrackOptions below = options;
  below.detect.plate_y_px = *touch_row;
  TrackResult t;
  try {
    t = track_against_plate_line(source, below);
  } catch (const Error& e) {
    r.warnings.insert(r.warnings.begin(), "tracking again with the plate line at row " + format_sig(*touch_row, 5) +
                      " failed (" + e.what() + "): kept as found");
    return r;
  }
  const std::string seen = "the flights meet with the particle's centre below the plate line found (row " +
                           format_sig(*r.plate_y_px, 5) + ": the far edge of a plate seen from above?)";
  const std::string again = "; tracked again with the plate line at row " + format_sig(*touch_row, 5) + ", where they touch, ";
  if (plausible_bounces(t) <= plausible_bounces(r)) {
    r.warnings.insert(r.warnings.begin(), seen + again + "it measured no more bounces: kept as found");
    return r;
  }
  if (const auto moved = bounce_moved_beyond_its_errors(r, t)) {
    r.warnings.insert(r.warnings.begin(), seen + again + "it measured more bounces, but the bounce at " +
                      format_sig(*moved, 4) + " s moved beyond its errors (the plate's top surface, a shadow or a "
                      "reflection on it, merged with the particle): kept as found");
    return r;
  }
  t.warnings.insert(t.warnings.begin(), seen + again + "kept: it measured more bounces, and the common ones agree");
  return t;
}

}  // namespace cor::tracker

#include "reference.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <opencv2/imgcodecs.hpp>  // flags only
#include <opencv2/imgproc.hpp>
#include <span>

#include "cor/common/error.hpp"
#include "cor/common/image_io.hpp"
#include "cor/common/strings.hpp"

namespace cor::tracker {

// Per-pixel median of a stack by Batcher's odd-even merge sort applied to whole images: each
// compare-exchange is a vectorised min/max over all pixels, some 30x faster than sorting pixel by pixel.
// The stack's images are overwritten.
cv::Mat per_pixel_median(std::vector<cv::Mat> stack) {
  const size_t n = stack.size();
  cv::Mat low;
  for (size_t p = 1; p < n; p <<= 1)
    for (size_t k = p; k >= 1; k >>= 1)
      for (size_t j = k % p; j + k < n; j += 2 * k)
        for (size_t i = 0; i < k && i + j + k < n; ++i)
          if ((i + j) / (2 * p) == (i + j + k) / (2 * p)) {
            cv::Mat& a = stack[i + j];
            cv::Mat& b = stack[i + j + k];
            cv::min(a, b, low);
            cv::max(a, b, b);
            std::swap(a, low);
          }
  return stack[n / 2];
}


namespace {
// The per-pixel median of frames spread over the sequence, computed on the raw pixels in bands of rows,
// two bands at a time in parallel. A source that reads part of a frame is read band by band, so that
// the stack in memory is a band of each frame (under 1 MB), not the frames (25 MB for 25 frames of
// 1152x864: first-touching that much memory costs more than the sorting); others are read whole.
// Also gives, per sampled frame, its 4x4 block means' absolute difference to the median (in pixel
// values), from which a particle resting in the median is found.
struct Median {
  cv::Mat image;
  std::vector<size_t> indices;        // the sampled frames
  std::vector<cv::Mat> block_change;  // CV_32F, one per sampled frame (empty when unreadable)
};
constexpr int kBlock = 4;

cv::Mat block_abs_change(const cv::Mat& frame, const cv::Mat& median) {
  cv::Mat f, m, d;
  frame.convertTo(f, CV_32F);
  median.convertTo(m, CV_32F);
  cv::absdiff(f, m, d);
  cv::Mat blocks;
  cv::resize(d(cv::Rect(0, 0, d.cols / kBlock * kBlock, d.rows / kBlock * kBlock)), blocks, cv::Size(d.cols / kBlock, d.rows / kBlock),
             0, 0, cv::INTER_AREA);
  return blocks;
}

Median median_of_frames(const FrameSource& source, int count) {
  const size_t n = std::min<size_t>(std::max(3, count), source.size());
  std::vector<size_t> indices;
  for (size_t k = 0; k < n; ++k) indices.push_back(n > 1 ? k * (source.size() - 1) / (n - 1) : 0);
  Median result;
  result.indices = indices;
  result.block_change.assign(n, cv::Mat());
  const bool by_band = source.reads_part_of_frames();
  // The frames when they are read whole (their size and type from the first readable one); one row
  // of the first readable frame when they are read by bands.
  std::vector<cv::Mat> whole(by_band ? 0 : n);
  cv::parallel_for_(cv::Range(0, static_cast<int>(whole.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      try {
        whole[k] = source.read(indices[k]);
      } catch (const Error&) {
        // an unreadable frame is reported when it is tracked
      }
    }
  });
  cv::Mat first;
  const cv::Range top_row(0, 1);
  for (size_t k = 0; k < n && first.empty(); ++k) {
    try {
      if (by_band)
        source.read_rows(indices[k], std::span(&top_row, 1), first);
      else
        first = whole[k];
    } catch (const Error&) {
    }
  }
  if (first.empty()) throw Error(source.description() + ": no readable frame for the median background");
  cv::Mat median(first.size(), first.type());
  const int rows = median.rows, band_rows = by_band ? 32 : (rows + 1) / 2 / kBlock * kBlock;
  for (size_t k = 0; k < n; ++k) result.block_change[k] = cv::Mat::zeros(rows / kBlock, median.cols / kBlock, CV_32F);
  std::vector<char> readable(n, 0);
  const int bands = (rows + band_rows - 1) / band_rows;
  std::atomic<bool> band_unreadable{false};
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    cv::Mat scratch;  // one frame buffer per worker, of which only the band's rows are ever written
    for (int b = range.start; b < range.end; ++b) {
      const cv::Range band(b * band_rows, std::min(rows, (b + 1) * band_rows));
      std::vector<cv::Mat> stack;
      std::vector<size_t> in_stack;
      for (size_t k = 0; k < n; ++k) {
        try {
          if (by_band) source.read_rows(indices[k], std::span(&band, 1), scratch);
          const cv::Mat* frame = by_band ? &scratch : &whole[k];
          if (frame->size() == median.size() && frame->type() == median.type()) {
            stack.push_back(frame->rowRange(band).clone());
            in_stack.push_back(k);
          }
        } catch (const Error&) {
        }
      }
      if (stack.empty()) {
        band_unreadable = true;
        continue;
      }
      std::vector<cv::Mat> copies;  // the median sorts its stack in place
      for (const cv::Mat& m : stack) copies.push_back(m.clone());
      per_pixel_median(std::move(copies)).copyTo(median.rowRange(band));
      const int block_rows = (band.end - band.start) / kBlock;
      if (block_rows == 0) continue;
      const cv::Rect whole_blocks(0, 0, median.cols / kBlock * kBlock, block_rows * kBlock);
      for (size_t s = 0; s < stack.size(); ++s) {
        const cv::Mat change = block_abs_change(stack[s](whole_blocks), median.rowRange(band)(whole_blocks));
        change.copyTo(result.block_change[in_stack[s]].rowRange(band.start / kBlock, band.start / kBlock + block_rows));
        readable[in_stack[s]] = 1;
      }
    }
  });
  if (band_unreadable) throw Error(source.description() + ": no readable frame for part of the median background");
  for (size_t k = 0; k < n; ++k)
    if (!readable[k]) result.block_change[k] = cv::Mat();
  result.image = median;
  return result;
}


// Each row replaced by its median (in place; 8-bit rows by their histograms): a reference for a back-lit
// view whose particle never leaves its place by more than its size but covers less than half of each row
// (the plate's rows stay as they are). The median is one of the row's values, so the type is kept.
void replace_rows_by_medians(cv::Mat& frame) {
  const size_t middle = static_cast<size_t>(frame.cols) / 2;
  cv::Mat row;
  for (int y = 0; y < frame.rows; ++y) {
    if (frame.type() == CV_8U) {
      std::array<int, 256> counts{};
      uchar* pixels = frame.ptr<uchar>(y);
      for (int x = 0; x < frame.cols; ++x) ++counts[pixels[x]];
      size_t below = 0;
      int level = 0;
      while (below + static_cast<size_t>(counts[level]) <= middle) below += static_cast<size_t>(counts[level++]);
      std::fill(pixels, pixels + frame.cols, static_cast<uchar>(level));
    } else {
      frame.row(y).convertTo(row, CV_32F);
      auto* values = row.ptr<float>();
      std::nth_element(values, values + middle, values + frame.cols);
      frame.row(y).setTo(values[middle]);
    }
  }
}

cv::Mat row_median_reference(const cv::Mat& frame) {
  cv::Mat out = frame.clone();
  replace_rows_by_medians(out);
  return out;
}

// `quick`: only particles that the whole-frame search sees at low resolution (DetectOptions).
std::optional<Detection> find_particle(const cv::Mat& reference, const cv::Mat& frame, const DetectOptions& options,
                                       double full_scale, bool quick = false) {
  DetectOptions probe = options;
  probe.mode = DetectionMode::subtract_then_threshold;
  probe.full_resolution_fallback = !quick;
  Detection d = Detector(reference, probe, full_scale).detect(frame);
  return d.found ? std::optional(d) : std::nullopt;
}


// Blocks that differ from the median in at least this many sampled frames are a place where something
// rests in some frames: a particle in flight crosses a block in one or two of frames spread over the
// recording.
int resting_count(size_t samples) { return std::max(3, static_cast<int>(std::ceil(0.2 * static_cast<double>(samples)))); }

// Whether frame k's changed blocks hold something outside `region` (dilated): the particle elsewhere.
bool changed_elsewhere(const cv::Mat& changed, const cv::Mat& region_dilated, int least_blocks) {
  cv::Mat outside = changed & ~region_dilated;
  return cv::countNonZero(outside) >= least_blocks;
}

// The median of the frames in which the particle is elsewhere, over `box` (pixels), into `median`.
void patch_from_frames(const FrameSource& source, const std::vector<size_t>& frames, const cv::Rect& box, cv::Mat& median) {
  std::vector<cv::Mat> stack;
  cv::Mat scratch;
  const cv::Range rows(box.y, box.y + box.height);
  for (size_t i : frames) {
    try {
      source.read_rows(i, std::span(&rows, 1), scratch);
      if (scratch.size() == median.size() && scratch.type() == median.type()) stack.push_back(scratch(box).clone());
    } catch (const Error&) {
    }
  }
  if (stack.empty()) return;
  per_pixel_median(std::move(stack)).copyTo(median(box));
}

// A particle held in view before its release, or at rest after the motion, in so many of the sampled
// frames that the median holds it, leaves a ghost in the frames where it is elsewhere. Such a place
// differs from the median in a group of frames that also show something elsewhere (the particle),
// while the frames that agree with the median there show nothing elsewhere (the particle is in the
// median's place). There the median is replaced by the median of the first group.
void remove_resting_particle(const FrameSource& source, Median& median, std::vector<std::string>& warnings) {
  std::vector<cv::Mat> changed(median.indices.size());
  std::vector<float> all;
  for (const cv::Mat& c : median.block_change)
    if (!c.empty())
      for (int y = 0; y < c.rows; y += 2)
        for (int x = 0; x < c.cols; x += 2) all.push_back(c.at<float>(y, x));
  if (all.empty()) return;
  std::nth_element(all.begin(), all.begin() + static_cast<long>(all.size() / 2), all.end());
  const double units = 255.0 / source.full_scale();
  const double level = 3 * all[all.size() / 2] + 5 / units;  // noise of block means, plus 5 grey levels
  cv::Mat count;
  for (size_t k = 0; k < changed.size(); ++k) {
    if (median.block_change[k].empty()) continue;
    changed[k] = median.block_change[k] > level;
    if (count.empty()) count = cv::Mat::zeros(changed[k].size(), CV_32S);
    cv::add(count, changed[k] / 255, count, cv::noArray(), CV_32S);
  }
  if (count.empty()) return;
  const cv::Mat resting = count >= resting_count(changed.size());
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(resting, labels, stats, centroids, 8, CV_32S);
  for (int r = 1; r < n; ++r) {
    const int area = stats.at<int>(r, cv::CC_STAT_AREA);
    if (area < 2) continue;
    const cv::Mat region = labels == r;
    cv::Mat region_dilated;
    cv::dilate(region, region_dilated, cv::Mat(), cv::Point(-1, -1), 2);
    std::vector<size_t> differ, agree;
    int differ_elsewhere = 0, agree_elsewhere = 0;
    for (size_t k = 0; k < changed.size(); ++k) {
      if (changed[k].empty()) continue;
      const bool differs = cv::countNonZero(changed[k] & region) * 2 >= area;
      const bool elsewhere = changed_elsewhere(changed[k], region_dilated, std::max(2, area / 4));
      (differs ? differ : agree).push_back(median.indices[k]);
      (differs ? differ_elsewhere : agree_elsewhere) += elsewhere;
    }
    if (differ.empty() || agree.empty()) continue;
    const double differ_share = static_cast<double>(differ_elsewhere) / static_cast<double>(differ.size());
    const double agree_share = static_cast<double>(agree_elsewhere) / static_cast<double>(agree.size());
    if (!(differ_share >= 0.5 && differ_share > agree_share + 0.3)) continue;
    const cv::Rect blocks(stats.at<int>(r, cv::CC_STAT_LEFT) - 1, stats.at<int>(r, cv::CC_STAT_TOP) - 1,
                          stats.at<int>(r, cv::CC_STAT_WIDTH) + 2, stats.at<int>(r, cv::CC_STAT_HEIGHT) + 2);
    const cv::Rect box = cv::Rect(blocks.x * kBlock, blocks.y * kBlock, blocks.width * kBlock, blocks.height * kBlock) &
                         cv::Rect(0, 0, median.image.cols, median.image.rows);
    patch_from_frames(source, differ, box, median.image);
    warnings.push_back("something rests at x " + std::to_string(box.x + box.width / 2) + ", y " +
                       std::to_string(box.y + box.height / 2) + " px in " + std::to_string(agree.size()) + " of " +
                       std::to_string(agree.size() + differ.size()) + " sampled frames (a particle held before its "
                       "release, or at rest): the reference there is the median of the " +
                       std::to_string(differ.size()) + " frames in which it is elsewhere");
  }
}

// The first frame is the reference only if it is blank: a particle in it (compared with the median of
// the sequence) would leave a ghost in every difference. The median (rid of a resting particle) is the
// reference unless the particle moves less than its size, so that the median still holds it where the
// first frame shows it; then the first frame's row medians are.
cv::Mat automatic_background(const FrameSource& source, const TrackOptions& options, std::vector<std::string>& warnings) {
  const double full_scale = source.full_scale();
  cv::Mat first = source.read(0);
  if (source.size() < 5) return first;
  Median sampled = median_of_frames(source, options.median_frames);
  if (sampled.image.size() != first.size() || sampled.image.type() != first.type()) return first;
  remove_resting_particle(source, sampled, warnings);
  const cv::Mat& median = sampled.image;
  const std::optional<Detection> in_first = find_particle(median, first, options.detect, full_scale);
  if (!in_first) return first;
  // Looked for in the median against the median's own row medians (built in the first frame's memory:
  // fresh memory is dear, ~4 ms per MB here), by the quick search unless the particle is small.
  cv::Mat check_reference = std::move(first);
  median.copyTo(check_reference);  // same size and type: no new memory
  replace_rows_by_medians(check_reference);
  const bool quick = in_first->diameter_px >= 16;  // four 4x4 blocks across: the block search sees it
  const std::optional<Detection> in_median = find_particle(check_reference, median, options.detect, full_scale, quick);
  // What the median holds must be where the first frame shows the particle (what the first frame's
  // difference shows of it may be a crescent, so only the place is compared), not a shadow elsewhere.
  const bool same_particle = in_median && std::hypot(in_median->x_px - in_first->x_px, in_median->y_px - in_first->y_px) <
                                              std::max(10.0, in_median->diameter_px);
  if (!same_particle) {
    warnings.push_back("the first frame shows the particle: the reference is the per-pixel median of " +
                       std::to_string(sampled.indices.size()) + " frames");
    return median;
  }
  warnings.push_back("the particle is in every frame and moves less than its size: the reference is the first "
                     "frame with each row replaced by its median (give --background FILE for a better one)");
  return row_median_reference(source.read(0));
}

}  // namespace

cv::Mat build_background(const FrameSource& source, const TrackOptions& options, std::vector<std::string>& warnings) {
  switch (options.background) {
    case BackgroundKind::automatic:
      return automatic_background(source, options, warnings);
    case BackgroundKind::first_frame:
      return source.read(0);
    case BackgroundKind::median: {
      Median sampled = median_of_frames(source, options.median_frames);
      remove_resting_particle(source, sampled, warnings);
      return sampled.image;
    }
    case BackgroundKind::row_median:
      return row_median_reference(source.read(0));
    case BackgroundKind::file: {
      cv::Mat image = image_io::read(options.background_file, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
      image = to_single_channel(image, options.background_file.string(), source.channel_mix());
      return to_float_grey(image, image.depth() == CV_16U ? 65535.0 : 255.0);
    }
  }
  throw Error("internal: unknown background kind");
}

}  // namespace cor::tracker

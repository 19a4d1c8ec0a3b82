#include "channel.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"
#include "median.hpp"
#include "reference.hpp"

namespace cor::tracker {
namespace {

// Frames as float BGR in 8-bit units, shrunk by a whole factor so that the longer side is at most 640
// pixels: the choice needs the particle's colour, not its edge. Each frame is read and shrunk by means of
// f x f blocks in one pass over its pixels (integer sums, exact), with no full-size float image: 25 of
// those would be 600 MB of fresh memory for full-HD frames, and first touching memory is dear here.
template <typename Pixel>
void add_row_blocks(const Pixel* in, int channels, int blocks, int factor, uint32_t* sums) {
  for (int bx = 0; bx < blocks; ++bx, sums += 3)
    for (int k = 0; k < factor; ++k, in += channels) {
      sums[0] += in[0];
      sums[1] += in[1];
      sums[2] += in[2];
    }
}

cv::Mat shrunk_bgr(const cv::Mat& native, int factor) {
  const int channels = native.channels();
  const cv::Size size(native.cols / factor, native.rows / factor);
  cv::Mat out(size, CV_32FC3);
  const float weight = (native.depth() == CV_16U ? 1.0f / 257 : 1.0f) / static_cast<float>(factor * factor);
  std::vector<uint32_t> sums(static_cast<size_t>(size.width) * 3);
  for (int y = 0; y < size.height; ++y) {
    std::fill(sums.begin(), sums.end(), 0u);
    for (int r = y * factor; r < (y + 1) * factor; ++r) {
      if (native.depth() == CV_16U)
        add_row_blocks(native.ptr<uint16_t>(r), channels, size.width, factor, sums.data());
      else
        add_row_blocks(native.ptr<uchar>(r), channels, size.width, factor, sums.data());
    }
    float* o = out.ptr<float>(y);
    for (size_t k = 0; k < sums.size(); ++k) o[k] = static_cast<float>(sums[k]) * weight;
  }
  return out;
}

std::vector<cv::Mat> sample_frames(const FrameSource& source, int samples) {
  const size_t n = std::min<size_t>(static_cast<size_t>(std::max(3, samples)), source.size());
  std::vector<cv::Mat> frames;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = n > 1 ? k * (source.size() - 1) / (n - 1) : 0;
    cv::Mat native;
    try {
      native = source.read_native(i);
    } catch (const Error&) {
      continue;  // an unreadable frame is reported when it is tracked
    }
    if (native.channels() < 3 || (native.depth() != CV_8U && native.depth() != CV_16U)) continue;
    const int factor = std::max(1, (std::max(native.cols, native.rows) + 639) / 640);
    cv::Mat bgr = shrunk_bgr(native, factor);
    native.release();  // a video source's reused buffer, free for the next read
    if (!frames.empty() && bgr.size() != frames.front().size()) continue;
    frames.push_back(std::move(bgr));
  }
  return frames;
}

// The per-pixel median colour, by the sorting network of per_pixel_median (the same order statistic as
// sorting each pixel's values) over bands of rows, so that the copies it sorts stay small.
cv::Mat median_colour(const std::vector<cv::Mat>& frames) {
  cv::Mat median(frames.front().size(), CV_32FC3);
  constexpr int kBand = 16;
  for (int y = 0; y < median.rows; y += kBand) {
    const cv::Range rows(y, std::min(median.rows, y + kBand));
    std::vector<cv::Mat> band;
    band.reserve(frames.size());
    for (const cv::Mat& f : frames) band.push_back(f.rowRange(rows).clone());
    per_pixel_median(std::move(band)).copyTo(median.rowRange(rows));
  }
  return median;
}

cv::Vec3f unit(const cv::Vec3f& v) {
  const double n = cv::norm(v);
  return n > 0 ? v * static_cast<float>(1 / n) : cv::Vec3f(0, 0, 0);
}
}  // namespace

ChannelChoice choose_channel(const FrameSource& source, int samples) {
  ChannelChoice out;
  out.reason = "monochrome frames";
  if (!source.colour()) return out;
  const std::vector<cv::Mat> frames = sample_frames(source, samples);
  out.reason = "grey: too few colour frames to compare";
  if (frames.size() < 3) return out;
  const cv::Mat median = median_colour(frames);
  const cv::Vec3f luminance(0.114f, 0.587f, 0.299f);  // B, G, R (ITU-R BT.601, as OpenCV's grey)

  // The changes of every sampled frame against the median: along the background's own colour (light,
  // shadow, the grey levels of a grey particle) and off it (a coloured particle).
  std::vector<float> grey_changes, colour_changes;
  cv::Vec3f mean_background(0, 0, 0);
  for (int y = 0; y < median.rows; ++y)
    for (int x = 0; x < median.cols; ++x) mean_background += median.at<cv::Vec3f>(y, x);
  const cv::Vec3f background_axis = unit(mean_background);
  // Each pixel's own background colour direction, and a frame's change there off that direction
  // (computed where needed rather than kept: 25 frames of them would be ~70 MB of fresh memory).
  std::vector<cv::Vec3f> axes(median.total());
  for (int y = 0, p = 0; y < median.rows; ++y)
    for (int x = 0; x < median.cols; ++x, ++p) {
      const cv::Vec3f m = median.at<cv::Vec3f>(y, x);
      axes[static_cast<size_t>(p)] = cv::norm(m) > 10 ? unit(m) : background_axis;
    }
  const auto* background = median.ptr<cv::Vec3f>();  // continuous
  auto change = [&](size_t k, size_t p) { return frames[k].ptr<cv::Vec3f>()[p] - background[p]; };
  auto off_axis = [&](const cv::Vec3f& d, size_t p) { return d - axes[p] * d.dot(axes[p]); };
  const int stride = std::max(1, static_cast<int>(median.total() / 20000));  // noise from ~20,000 pixels a frame
  for (size_t k = 0; k < frames.size(); ++k)
    for (size_t p = 0; p < median.total(); p += static_cast<size_t>(stride)) {
      const cv::Vec3f d = change(k, p);
      grey_changes.push_back(std::abs(d.dot(luminance)));
      colour_changes.push_back(static_cast<float>(cv::norm(off_axis(d, p))));
    }
  // |grey change| of noise is half-normal (median 0.674 sigma); |off-axis change| is Rayleigh-like
  // (median 1.18 sigma).
  const double grey_sigma = std::max(0.3, median_in_place(grey_changes) / 0.6745);
  const double colour_sigma = std::max(0.3, median_in_place(colour_changes) / 1.1774);
  const double strong_level = std::max(20.0, 6 * colour_sigma);
  const int least_pixels = std::max(4, static_cast<int>(median.total() / 40000));
  cv::Vec3f direction(0, 0, 0);
  int frames_with_colour = 0;
  std::vector<cv::Point> strong_pixels;  // (frame, pixel)
  for (size_t k = 0; k < frames.size(); ++k) {
    int count = 0;
    for (size_t p = 0; p < median.total(); ++p) {
      const cv::Vec3f off = off_axis(change(k, p), p);
      if (cv::norm(off) > strong_level) {
        direction += off;
        strong_pixels.emplace_back(static_cast<int>(k), static_cast<int>(p));
        ++count;
      }
    }
    frames_with_colour += count >= least_pixels;
  }
  out.reason = "grey: nothing in view changes colour";
  if (frames_with_colour < 2) return out;
  direction -= background_axis * direction.dot(background_axis);
  direction = unit(direction);
  if (cv::norm(direction) == 0) return out;

  // How well each channel shows the pixels that changed colour: their median contrast in noise sigmas.
  std::vector<float> along, grey_there;
  for (const cv::Point& kp : strong_pixels) {
    const int y = kp.y / median.cols, x = kp.y % median.cols;
    const cv::Vec3f d = frames[static_cast<size_t>(kp.x)].at<cv::Vec3f>(y, x) - median.at<cv::Vec3f>(y, x);
    along.push_back(d.dot(direction));
    grey_there.push_back(std::abs(d.dot(luminance)));
  }
  const double colour_contrast = median_in_place(along) / colour_sigma;
  const double grey_contrast = median_in_place(grey_there) / grey_sigma;
  if (!(colour_contrast >= 8 && colour_contrast >= 0.5 * grey_contrast)) {
    out.reason = "grey: the colour contrast (" + format_sig(colour_contrast, 3) + " noise sigmas) is below the grey "
                 "contrast's (" + format_sig(grey_contrast, 3) + ")";
    return out;
  }
  // The particle at most ~150 levels above a background placed at 64.
  std::vector<float> high = along;
  std::nth_element(high.begin(), high.begin() + static_cast<long>(0.95 * (high.size() - 1)), high.end());
  const float gain = std::clamp(150.0f / std::max(1.0f, high[static_cast<size_t>(0.95 * (high.size() - 1))]), 1.0f, 3.0f);
  std::vector<float> background_level;
  for (int y = 0; y < median.rows; y += 4)
    for (int x = 0; x < median.cols; x += 4) background_level.push_back(median.at<cv::Vec3f>(y, x).dot(direction));
  out.mix.grey = false;
  out.mix.weights = direction * gain;
  out.mix.offset = 64 - gain * median_in_place(background_level);
  out.reason = "colour: the particle's colour change stands out by " + format_sig(colour_contrast, 3) +
               " noise sigmas (grey levels: " + format_sig(grey_contrast, 3) + "), shadows do not change colour";
  return out;
}

}  // namespace cor::tracker

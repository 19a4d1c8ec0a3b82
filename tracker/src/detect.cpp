#include "cor/tracker/detect.hpp"

#include <algorithm>
#include <functional>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <type_traits>
#include <vector>

#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"
#include "components.hpp"
#include "masks.hpp"

namespace cor::tracker {

std::string flags_text(unsigned flags) {
  static const std::pair<unsigned, const char*> names[] = {
      {kNoParticle, "no_particle"},   {kTouchesPlate, "touches_plate"}, {kTouchesBorder, "touches_border"},
      {kSecondParticle, "second_particle"}, {kUnreadable, "unreadable"}, {kFitOutlier, "fit_outlier"},
      {kInContact, "in_contact"}, {kInconsistent, "inconsistent"}};
  std::string text;
  for (auto [bit, name] : names)
    if (flags & bit) {
      if (!text.empty()) text += '|';
      text += name;
    }
  return text;
}

const char* phase_name(Phase phase) {
  switch (phase) {
    case Phase::none: return "none";
    case Phase::held: return "held";
    case Phase::flight: return "flight";
    case Phase::contact: return "contact";
    case Phase::rest: return "rest";
    case Phase::after_end: return "after_end";
  }
  return "none";
}

cv::Mat to_float_grey(const cv::Mat& frame, double full_scale) {
  cv::Mat out;
  frame.convertTo(out, CV_32F, 255.0 / full_scale);
  return out;
}

std::optional<double> find_plate_row(const cv::Mat& background, double grey_units) {
  cv::Mat row_means;
  cv::reduce(background, row_means, 1, cv::REDUCE_AVG, CV_64F);
  const int rows = background.rows;
  std::vector<double> steps;
  int best_row = -1;
  double best_step = 0;
  for (int r = std::max(1, rows / 3); r < rows; ++r) {
    double step = grey_units * std::abs(row_means.at<double>(r) - row_means.at<double>(r - 1));
    steps.push_back(step);
    if (step > best_step) best_step = step, best_row = r;
  }
  if (steps.empty()) return std::nullopt;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  double typical = steps[steps.size() / 2];
  // A plate edge is a step of many grey levels, far above the row-to-row changes of the light field.
  if (best_step < 8.0 || best_step < 20 * typical) return std::nullopt;
  return static_cast<double>(best_row);
}

namespace {
double median_of(std::vector<float>& values) {
  if (values.empty()) return 0;
  auto mid = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

// Otsu's level, in grey levels, of an image whose values are `grey_units` grey levels each.
double otsu_level(const cv::Mat& image, double grey_units = 1.0) {
  cv::Mat as8;
  image.convertTo(as8, CV_8U, grey_units);
  cv::Mat ignored;
  return cv::threshold(as8, ignored, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
}

struct Blob {
  cv::Rect box;        // in region coordinates
  cv::Mat filled;      // CV_8U mask over `box`, holes filled
  cv::Mat holes;       // the filled-in pixels
  double area = 0, circularity = 0;
  cv::Point2d centre;  // rough, region coordinates
};

Blob describe_blob(const cv::Mat& labels, int label, const cv::Rect& box, bool fill_holes) {
  Blob blob;
  blob.box = box;
  blob.filled.create(box.size(), CV_8U);
  for (int y = 0; y < box.height; ++y) {
    const int* l = labels.ptr<int>(box.y + y) + box.x;
    uchar* f = blob.filled.ptr<uchar>(y);
    for (int x = 0; x < box.width; ++x) f[x] = l[x] == label ? 255 : 0;
  }
  blob.holes = fill_holes ? enclosed_holes(blob.filled) : cv::Mat::zeros(box.size(), CV_8U);
  if (fill_holes) blob.filled |= blob.holes;
  long area = 0, sx = 0, sy = 0;  // integers: exact, and kept in registers
  for (int y = 0; y < box.height; ++y) {
    const uchar* f = blob.filled.ptr<uchar>(y);
    for (int x = 0; x < box.width; ++x)
      if (f[x]) ++area, sx += x, sy += y;
  }
  blob.area = static_cast<double>(area);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(blob.filled, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);  // leaves its input as it was
  double perimeter = 0;
  for (const auto& c : contours) perimeter = std::max(perimeter, cv::arcLength(c, true));
  blob.circularity = perimeter > 0 ? std::min(1.0, 4 * M_PI * blob.area / (perimeter * perimeter)) : 0;
  blob.centre = area > 0 ? cv::Point2d(box.x + static_cast<double>(sx) / blob.area, box.y + static_cast<double>(sy) / blob.area)
                         : cv::Point2d(box.x, box.y);
  return blob;
}

// Per-pixel weights of a blob (of `area` filled pixels) over `outer` (its box and a margin): its share of
// the particle's contrast, clamped to [0, 1], zero beyond a 5x5 dilation of the blob, one in its filled
// holes and its 3x3-eroded interior; the thesis mode weighs the filled blob's pixels 1.
cv::Mat blob_weights(const cv::Mat& filled, const cv::Mat& holes, double area, const cv::Mat& diff, bool thesis,
                     const cv::Mat& frame, const cv::Mat& reference) {
  cv::Mat weights(filled.size(), CV_64F);
  if (thesis) {
    for (int y = 0; y < filled.rows; ++y)
      for (int x = 0; x < filled.cols; ++x) weights.at<double>(y, x) = filled.at<uchar>(y, x) * (1.0 / 255);
    return weights;
  }
  const cv::Mat eroded = erode_square3(filled), dilated = dilate_ellipse5(filled);
  // The particle's contrast: the median over (at most ~250 of) its interior pixels.
  std::vector<float> interior, particle_level, background_level;
  const int every = std::max(1, static_cast<int>(area / 250));
  int seen = 0;
  for (int y = 0; y < filled.rows; ++y)
    for (int x = 0; x < filled.cols; ++x)
      if (eroded.at<uchar>(y, x) && !holes.at<uchar>(y, x) && seen++ % every == 0) {
        interior.push_back(diff.at<float>(y, x));
        particle_level.push_back(frame.at<float>(y, x));
        background_level.push_back(reference.at<float>(y, x));
      }
  const double contrast = std::max(1e-3, median_of(interior)), scale = 1.0 / contrast;
  // An edge pixel's contrast is the particle's level against the background behind that pixel, which
  // differs from the interior's where the particle lies over a brighter or darker part of the scene (the
  // top of a plate seen from above, a shadow): there the share of one interior contrast would cut the
  // particle's edge and move its centre. For an opaque particle (its interior is its own level against the
  // background: most of the median contrast) each edge pixel's share is rescaled by the ratio of the
  // background's contrast behind the interior to that behind the pixel (within 0.5-2; exactly 1 on a
  // uniform background). A transparent bead's interior is partly the background seen through it: kept.
  const double particle = median_of(particle_level), behind = median_of(background_level);
  const double own_contrast = std::abs(particle - behind);
  const bool opaque = own_contrast > 0.5 * contrast;
  for (int y = 0; y < filled.rows; ++y) {
    const float* d = diff.ptr<float>(y);
    const float* b = reference.ptr<float>(y);
    double* w = weights.ptr<double>(y);
    for (int x = 0; x < filled.cols; ++x) {
      // The interior is solid particle: weight 1 there keeps the diameter measure exact for shaded or
      // transparent particles whose inside is not uniformly dark.
      if (eroded.at<uchar>(y, x) || holes.at<uchar>(y, x)) {
        w[x] = 1;
      } else if (!dilated.at<uchar>(y, x)) {
        w[x] = 0;
      } else {
        const double local = opaque ? std::clamp(std::abs(particle - b[x]) / own_contrast, 0.5, 2.0) : 1.0;
        w[x] = std::clamp(static_cast<double>(d[x]) * scale / local, 0.0, 1.0);
      }
    }
  }
  return weights;
}

// Intensity-weighted centroid and blur-immune diameter of a blob. Each pixel's weight is its share of
// the particle's contrast (so edge pixels count by coverage), 1 in filled holes.
// `levels(outer, frame, reference)` gives the frame's and the reference's pixels over `outer` (a rectangle of
// the region) in grey levels, the frame's light gain removed (not called in the thesis mode).
void refine(const Blob& blob, const cv::Mat& diff, const cv::Rect& region, bool thesis,
            const std::function<void(const cv::Rect&, cv::Mat&, cv::Mat&)>& levels, Detection& d) {
  const int pad = 3;
  cv::Rect outer(blob.box.x - pad, blob.box.y - pad, blob.box.width + 2 * pad, blob.box.height + 2 * pad);
  outer &= cv::Rect(0, 0, diff.cols, diff.rows);
  cv::Mat filled = cv::Mat::zeros(outer.size(), CV_8U), holes = filled.clone();
  cv::Rect inner(blob.box.x - outer.x, blob.box.y - outer.y, blob.box.width, blob.box.height);
  blob.filled.copyTo(filled(inner));
  blob.holes.copyTo(holes(inner));
  cv::Mat frame_levels, reference_levels;
  if (!thesis) levels(outer, frame_levels, reference_levels);
  const cv::Mat weights = blob_weights(filled, holes, blob.area, diff(outer), thesis, frame_levels, reference_levels);
  double sw = 0, sx = 0, sy = 0;
  for (int y = 0; y < weights.rows; ++y) {
    const double* w = weights.ptr<double>(y);
    for (int x = 0; x < weights.cols; ++x) {
      sw += w[x];
      sx += w[x] * (x + 0.5);
      sy += w[x] * (y + 0.5);
    }
  }
  double mx = sx / sw, my = sy / sw, sxx = 0, syy = 0, sxy = 0;
  for (int y = 0; y < weights.rows; ++y) {
    const double* w = weights.ptr<double>(y);
    for (int x = 0; x < weights.cols; ++x) {
      double dx = x + 0.5 - mx, dy = y + 0.5 - my;
      sxx += w[x] * dx * dx, syy += w[x] * dy * dy, sxy += w[x] * dx * dy;
    }
  }
  sxx /= sw, syy /= sw, sxy /= sw;
  double minor = 0.5 * (sxx + syy) - std::sqrt(0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy);
  d.x_px = region.x + outer.x + mx;
  d.y_px = region.y + outer.y + my;
  // A uniform disk has variance R^2/4 along every axis; blur only stretches the major axis.
  d.diameter_px = 4 * std::sqrt(std::max(0.0, minor));
  d.area_px = blob.area;
  d.circularity = blob.circularity;
  d.bottom_px = region.y + blob.box.y + blob.box.height;
  const double left = region.x + blob.box.x, right = left + blob.box.width, top = region.y + blob.box.y;
  d.reach_x_px = std::max(d.x_px - left, right - d.x_px);
  d.reach_y_px = std::max(d.y_px - top, d.bottom_px - d.y_px);
}
}  // namespace

namespace {
// One row of 4x4 block means of 8-bit rows r0..r3: sums in integers (exact), times `weight`. Also
// compiled for AVX2 (chosen at load time): integer sums and one float multiply each, the same floats.
__attribute__((target_clones("avx2", "default"))) void block_row_means_8bit(const uchar* r0, const uchar* r1,
                                                                             const uchar* r2, const uchar* r3,
                                                                             int blocks, float weight, float* out) {
  for (int cx = 0; cx < blocks; ++cx) {
    const int x = 4 * cx;
    const int sum = r0[x] + r0[x + 1] + r0[x + 2] + r0[x + 3] + r1[x] + r1[x + 1] + r1[x + 2] + r1[x + 3] + r2[x] +
                    r2[x + 1] + r2[x + 2] + r2[x + 3] + r3[x] + r3[x + 1] + r3[x + 2] + r3[x + 3];
    out[cx] = static_cast<float>(sum) * weight;
  }
}

// Means of kCoarse x kCoarse blocks of `image` (times `scale`) over `region`, which starts on the block grid.
// Integer pixels are summed in integers, a block's rows first (one vectorised pass over each row): the
// sums are exact, as float sums of integers below 2^24 are, so the means are the same floats.
template <typename Pixel>
cv::Mat block_means(const cv::Mat& image, const cv::Rect& region, int block, float scale) {
  const float weight = scale / static_cast<float>(block * block);
  if constexpr (std::is_same_v<Pixel, uchar>) {
    if (block == 4) {
      cv::Mat means(region.height / block, region.width / block, CV_32F);  // every element written
      for (int cy = 0; cy < means.rows; ++cy) {
        const int y = region.y + cy * block;
        block_row_means_8bit(image.ptr<uchar>(y) + region.x, image.ptr<uchar>(y + 1) + region.x,
                             image.ptr<uchar>(y + 2) + region.x, image.ptr<uchar>(y + 3) + region.x, means.cols,
                             weight, means.ptr<float>(cy));
      }
      return means;
    }
  }
  cv::Mat means = cv::Mat::zeros(region.height / block, region.width / block, CV_32F);
  if constexpr (std::is_integral_v<Pixel>) {
    using Sum = std::conditional_t<sizeof(Pixel) == 1, uint16_t, uint32_t>;  // block * 255 fits 16 bits
    std::vector<Sum> columns(static_cast<size_t>(means.cols * block));
    for (int cy = 0; cy < means.rows; ++cy) {
      std::fill(columns.begin(), columns.end(), Sum{0});
      for (int y = region.y + cy * block; y < region.y + (cy + 1) * block; ++y) {
        const Pixel* in = image.ptr<Pixel>(y) + region.x;
        Sum* column = columns.data();
        for (size_t x = 0; x < columns.size(); ++x) column[x] = static_cast<Sum>(column[x] + in[x]);
      }
      float* out = means.ptr<float>(cy);
      for (int cx = 0; cx < means.cols; ++cx) {
        uint32_t sum = 0;
        for (int k = 0; k < block; ++k) sum += columns[static_cast<size_t>(cx * block + k)];
        out[cx] = static_cast<float>(sum) * weight;
      }
    }
    return means;
  }
  for (int cy = 0; cy < means.rows; ++cy) {
    float* out = means.ptr<float>(cy);
    for (int y = region.y + cy * block; y < region.y + (cy + 1) * block; ++y) {
      const Pixel* in = image.ptr<Pixel>(y) + region.x;
      for (int cx = 0; cx < means.cols; ++cx) {
        float sum = 0;
        for (int k = 0; k < block; ++k) sum += static_cast<float>(in[cx * block + k]);
        out[cx] += sum;
      }
    }
    for (int cx = 0; cx < means.cols; ++cx) out[cx] *= weight;
  }
  return means;
}

// Calls f with a value of the image's pixel type (float, uint16_t or uchar): one dispatch for the
// per-pixel loops above, which are templates on that type.
template <typename F>
decltype(auto) with_pixel_type(const cv::Mat& image, F&& f) {
  switch (image.depth()) {
    case CV_32F:
      return f(float{});
    case CV_16U:
      return f(uint16_t{});
    case CV_8U:
      return f(uchar{});
  }
  throw Error("internal: frames must be 8- or 16-bit integer or float");
}

// The same for a pair of images (a frame and its reference), each of its own pixel type.
template <typename F>
decltype(auto) with_pixel_types(const cv::Mat& a, const cv::Mat& b, F&& f) {
  return with_pixel_type(a, [&](auto pixel_a) {
    return with_pixel_type(b, [&](auto pixel_b) { return f(pixel_a, pixel_b); });
  });
}

cv::Mat block_means_of(const cv::Mat& image, const cv::Rect& region, int block, float scale) {
  return with_pixel_type(image, [&](auto pixel) { return block_means<decltype(pixel)>(image, region, block, scale); });
}
}  // namespace

Detector::Detector(cv::Mat background, DetectOptions options, double full_scale)
    : background_(std::move(background)), options_(std::move(options)), to_grey_units_(255.0 / full_scale) {
  const int type = background_.type();
  if (background_.empty() || (type != CV_32F && type != CV_8U && type != CV_16U))
    throw Error("internal: the reference must be one channel of float, 8- or 16-bit pixels");
  const double units = grey_units(background_);
  const cv::Rect frame(0, 0, background_.cols, background_.rows);
  if (options_.roi && ((*options_.roi & frame).area() == 0 || (*options_.roi & frame) != *options_.roi))
    throw SettingError("detect.roi", std::to_string(options_.roi->x) + "," + std::to_string(options_.roi->y) + "," +
                                         std::to_string(options_.roi->width) + "," + std::to_string(options_.roi->height) +
                                         " is not inside the " + std::to_string(frame.width) + "x" +
                                         std::to_string(frame.height) + " image");
  const cv::Rect view = options_.roi.value_or(frame);
  if (options_.plate_y_px) {
    plate_y_ = options_.plate_y_px;
  } else if (auto row = find_plate_row(background_(view), units)) {
    plate_y_ = *row + view.y;
  }
  if (plate_y_ && (*plate_y_ <= 0 || *plate_y_ > background_.rows))
    throw SettingError("detect.plate_y_px", format_sig(*plate_y_, 6) + " is outside the image (0.." +
                     std::to_string(background_.rows) + ")");
  if (options_.mode == DetectionMode::thesis) background_level_ = otsu_level(background_, units);
  background_coarse_ = block_means_of(background_, cv::Rect(0, 0, background_.cols, background_.rows), kCoarse,
                                      static_cast<float>(units));
}

cv::Mat Detector::region_as_float(const cv::Mat& frame, const cv::Rect& region) const {
  if (frame.type() == CV_32F) return frame(region);
  cv::Mat out;
  frame(region).convertTo(out, CV_32F, to_grey_units_);
  return out;
}

namespace {
template <typename Pixel, typename Reference>
void gain_samples(const cv::Mat& frame, const cv::Mat& background, const std::vector<int>& rows, double scale,
                  double reference_scale, std::vector<float>& out) {
  // 250 ratios give the light gain to 0.12% (the median of N ratios of noise sigma s scatters by
  // 1.25 s / sqrt(N); s ~ 1.5% for 3 grey levels of noise on 200), a few tenths of a grey level: a
  // particle crossing a sampled row is an outlier that the median ignores.
  const int step = std::max(1, static_cast<int>(frame.cols * rows.size() / 250));
  for (int y : rows) {
    const Pixel* f = frame.ptr<Pixel>(y);
    const Reference* b = background.ptr<Reference>(y);
    for (int x = step / 2; x < frame.cols; x += step) {
      const double reference = b[x] * reference_scale;
      if (reference > 10) out.push_back(static_cast<float>(f[x] * scale / reference));
    }
  }
}
}  // namespace

double Detector::light_gain(const cv::Mat& frame, const cv::Rect& region) const {
  if (!options_.compensate_flicker || options_.mode == DetectionMode::thesis) return 1.0;
  // Whole rows of the search region, which is all that a windowed search reads: eight rows spread over
  // it, across the full width of the view, where the particle is a few percent of the pixels.
  std::vector<int> rows;
  const int count = std::min(8, region.height);
  for (int k = 0; k < count; ++k) rows.push_back(region.y + (2 * k + 1) * region.height / (2 * count));
  std::vector<float> ratios;
  ratios.reserve(300);
  with_pixel_types(frame, background_, [&](auto pixel, auto reference) {
    gain_samples<decltype(pixel), decltype(reference)>(frame, background_, rows, grey_units(frame),
                                                       grey_units(background_), ratios);
  });
  double gain = median_of(ratios);
  return gain > 0.2 && gain < 5 ? gain : 1.0;
}

cv::Rect Detector::search_region(const std::optional<cv::Rect>& window) const {
  const cv::Rect frame = options_.roi.value_or(cv::Rect(0, 0, background_.cols, background_.rows));
  cv::Rect region = window ? *window & frame : frame;
  if (plate_y_ && options_.mode != DetectionMode::thesis)
    region.height = std::max(0, std::min(region.height, static_cast<int>(*plate_y_) - region.y));
  return region;
}

std::vector<cv::Range> Detector::rows_needed(const std::optional<cv::Rect>& window) const {
  const cv::Rect region = search_region(window);
  // The thesis mode thresholds the whole frame (Otsu), so it needs every row.
  if (!window || options_.mode == DetectionMode::thesis) return {cv::Range(0, background_.rows)};
  return {cv::Range(region.y, region.y + region.height)};
}

namespace {
// |frame * scale - background| over `region`, in one pass (no float copy of the frame).
template <typename Pixel, typename Reference>
cv::Mat scaled_absdiff(const cv::Mat& frame, const cv::Mat& background, const cv::Rect& region, float scale,
                       float reference_scale) {
  cv::Mat out(region.size(), CV_32F);
  for (int y = 0; y < region.height; ++y) {
    const Pixel* f = frame.ptr<Pixel>(region.y + y) + region.x;
    const Reference* b = background.ptr<Reference>(region.y + y) + region.x;
    float* o = out.ptr<float>(y);
    for (int x = 0; x < region.width; ++x)
      o[x] = std::abs(static_cast<float>(f[x]) * scale - static_cast<float>(b[x]) * reference_scale);
  }
  return out;
}
}  // namespace

cv::Mat Detector::difference(const cv::Mat& frame, const cv::Rect& region, double frame_scale) const {
  const auto scale = static_cast<float>(frame_scale);
  const auto reference_scale = static_cast<float>(grey_units(background_));
  return with_pixel_types(frame, background_, [&](auto pixel, auto reference) {
    return scaled_absdiff<decltype(pixel), decltype(reference)>(frame, background_, region, scale, reference_scale);
  });
}

namespace {
// 300 samples of a difference image put the noise sigma within ~6%: the sampled pixels' grid step.
int noise_sample_step(const cv::Size& size) {
  return std::max(1, static_cast<int>(std::sqrt(static_cast<double>(size.area()) / 300.0)));
}
// Five noise sigmas, at least 3 grey levels, from the samples of |difference|: half-normal for noise,
// with the median at 0.674 sigma.
double noise_level(std::vector<float>& sample) { return std::max(5 * (median_of(sample) / 0.6745), 3.0); }
}  // namespace

double Detector::threshold_for(const cv::Mat& diff) const {
  if (options_.threshold) return *options_.threshold;
  // The threshold is five noise sigmas, or Otsu's level.
  std::vector<float> sample;
  const int step = noise_sample_step(diff.size());
  for (int y = 0; y < diff.rows; y += step)
    for (int x = 0; x < diff.cols; x += step) sample.push_back(diff.at<float>(y, x));
  return std::max(otsu_level(diff), noise_level(sample));
}

namespace {
// How many of n pixels have |f * scale - b * reference_scale| > level, in the arithmetic of
// scaled_absdiff. For 8-bit frames and references (the common case, and the one pass that a blank
// frame costs) also compiled for AVX2, chosen at load time where the processor has it: the same IEEE
// float operations (no fused multiply-add), eight at a time instead of four, so the same count.
template <typename Pixel, typename Reference>
int count_above(const Pixel* f, const Reference* b, int n, float scale, float reference_scale, float level) {
  int count = 0;
  for (int x = 0; x < n; ++x)
    count += std::abs(static_cast<float>(f[x]) * scale - static_cast<float>(b[x]) * reference_scale) > level;
  return count;
}
__attribute__((target_clones("avx2", "default"))) int count_above_8bit(const uchar* f, const uchar* b, int n,
                                                                        float scale, float reference_scale,
                                                                        float level) {
  return count_above(f, b, n, scale, reference_scale, level);
}

// Whether fewer than `least` pixels of `region` have |frame * scale - background * reference_scale| >
// `level`, stopping at the row where `least` is reached.
template <typename Pixel, typename Reference>
bool fewer_above(const cv::Mat& frame, const cv::Mat& background, const cv::Rect& region, float scale,
                 float reference_scale, float level, int least) {
  int count = 0;
  for (int y = 0; y < region.height && count < least; ++y) {
    const Pixel* f = frame.ptr<Pixel>(region.y + y) + region.x;
    const Reference* b = background.ptr<Reference>(region.y + y) + region.x;
    if constexpr (std::is_same_v<Pixel, uchar> && std::is_same_v<Reference, uchar>)
      count += count_above_8bit(f, b, region.width, scale, reference_scale, level);
    else
      count += count_above(f, b, region.width, scale, reference_scale, level);
  }
  return count < least;
}
}  // namespace

bool Detector::nothing_to_find(const cv::Mat& frame, const cv::Rect& region) const {
  // The search thresholds |difference| at max(Otsu, five noise sigmas, 3) or the given level, and a
  // blob has at least min_area_px pixels above it: with fewer pixels above the lower bound that needs
  // no Otsu level (the same samples, the same arithmetic), it finds nothing. A blank frame is settled
  // so in one pass over its pixels, with no image made.
  const auto scale = static_cast<float>(frame_scale(frame, region));
  const auto reference_scale = static_cast<float>(grey_units(background_));
  return with_pixel_types(frame, background_, [&](auto pixel, auto reference) {
    using Pixel = decltype(pixel);
    using Reference = decltype(reference);
    double level = 0;
    if (options_.threshold) {
      level = *options_.threshold;
    } else {
      std::vector<float> sample;
      const int step = noise_sample_step(region.size());
      for (int y = 0; y < region.height; y += step) {
        const Pixel* f = frame.ptr<Pixel>(region.y + y) + region.x;
        const Reference* b = background_.ptr<Reference>(region.y + y) + region.x;
        for (int x = 0; x < region.width; x += step)
          sample.push_back(std::abs(static_cast<float>(f[x]) * scale - static_cast<float>(b[x]) * reference_scale));
      }
      level = noise_level(sample);
    }
    // A float threshold above this one compares as at least float(level).
    const int least = std::max(1, static_cast<int>(std::ceil(options_.min_area_px)));
    return fewer_above<Pixel, Reference>(frame, background_, region, scale, reference_scale, static_cast<float>(level),
                                         least);
  });
}

cv::Mat Detector::binary_thesis(const cv::Mat& raw, const cv::Rect& region) const {
  const cv::Mat frame = region_as_float(raw, cv::Rect(0, 0, raw.cols, raw.rows));
  double level = options_.threshold ? *options_.threshold : otsu_level(frame);
  cv::Mat frame_bin = frame(region) > level, ref_bin = background_(region) > background_level_ / grey_units(background_);
  cv::Mat diff;
  cv::absdiff(frame_bin, ref_bin, diff);
  return diff;
}

namespace {
// Of about the track's particle's size (blocks at the edge of a blob are partly covered: a wide range).
bool particle_sized(double area, double expected) { return area >= expected / 3 && area <= 3 * expected; }
}  // namespace

std::optional<Detector::CoarseHit> Detector::coarse_search(const cv::Mat& frame, const cv::Rect& searched,
                                                            const std::optional<cv::Point2d>& predicted,
                                                            std::optional<double> expected_area) const {
  // The blocks inside the searched region (a region of interest need not start on the block grid).
  const int bx = (searched.x + kCoarse - 1) / kCoarse, by = (searched.y + kCoarse - 1) / kCoarse;
  const cv::Rect blocks(bx, by, (searched.x + searched.width) / kCoarse - bx, (searched.y + searched.height) / kCoarse - by);
  const cv::Rect region(blocks.x * kCoarse, blocks.y * kCoarse, blocks.width * kCoarse, blocks.height * kCoarse);
  const auto scale = static_cast<float>(frame_scale(frame, region));
  cv::Mat diff = block_means_of(frame, region, kCoarse, scale);
  cv::absdiff(diff, background_coarse_(blocks), diff);
  const Components components = label_components(diff > threshold_for(diff), false);
  const int least_area = std::max(2, static_cast<int>(options_.min_area_px / (kCoarse * kCoarse)));
  int largest = 0;
  for (const Component& c : components.items) largest = std::max(largest, c.area);
  if (largest < least_area) return std::nullopt;
  const Component* best = nullptr;
  double best_score = 0;
  for (const Component& c : components.items) {
    if (c.area < least_area) continue;
    const cv::Point2d centre(region.x + (c.box.x + 0.5 * c.box.width) * kCoarse,
                             region.y + (c.box.y + 0.5 * c.box.height) * kCoarse);
    const bool candidate = expected_area ? particle_sized(c.area * kCoarse * kCoarse, *expected_area)
                                         : c.area >= 0.25 * largest;
    const double score = predicted && candidate ? cv::norm(centre - *predicted) : 1e12 - c.area;
    if (!best || score < best_score) best = &c, best_score = score;
  }
  CoarseHit hit;
  for (const Component& c : components.items) hit.second |= &c != best && c.area >= 0.5 * best->area;
  // The blob's blocks, one block and a few pixels wider on each side: its edge blocks were only partly covered.
  const int pad = kCoarse + 6;
  hit.window = cv::Rect(region.x + best->box.x * kCoarse - pad, region.y + best->box.y * kCoarse - pad,
                        best->box.width * kCoarse + 2 * pad, best->box.height * kCoarse + 2 * pad);
  return hit;
}

Detection Detector::detect(const cv::Mat& frame, const std::optional<cv::Rect>& window,
                           const std::optional<cv::Point2d>& predicted, std::optional<double> expected_area) const {
  const bool thesis = options_.mode == DetectionMode::thesis;
  if (frame.size() != background_.size()) throw Error("internal: frame and reference differ in size");
  const cv::Rect region = search_region(window);
  Detection d;
  if (region.area() == 0) {
    d.flags = kNoParticle;
    return d;
  }
  // A whole frame is searched at low resolution first, then at full resolution around what it found:
  // a sixteenth of the work and memory. Anything unclear falls through to the full-resolution search.
  if (!window && !thesis && region.width >= 16 * kCoarse && region.height >= 16 * kCoarse) {
    if (auto hit = coarse_search(frame, region, predicted, expected_area)) {
      Detection fine = detect(frame, hit->window, predicted, expected_area);
      if (fine.found && !fine.cut_by_window) {
        if (hit->second) fine.flags |= kSecondParticle;
        return fine;
      }
    } else if (!options_.full_resolution_fallback || nothing_to_find(frame, region)) {
      d.flags = kNoParticle;
      return d;
    }
  }
  cv::Mat diff, binary;
  const double scale = thesis ? 1.0 : frame_scale(frame, region);  // computed once: the difference and the levels
  if (thesis) {
    binary = binary_thesis(frame, region);
    diff = cv::Mat();
    binary.convertTo(diff, CV_32F, 1.0 / 255);
  } else {
    diff = difference(frame, region, scale);
    d.threshold = threshold_for(diff);
    binary = diff > d.threshold;
  }
  const Components components = label_components(binary);
  std::vector<Blob> blobs;
  for (size_t k = 0; k < components.items.size(); ++k) {
    const Component& c = components.items[k];
    if (c.area < options_.min_area_px) continue;
    Blob blob = describe_blob(components.labels, static_cast<int>(k + 1), c.box, options_.fill_holes && !thesis);
    if (thesis || blob.circularity >= options_.min_circularity) blobs.push_back(std::move(blob));
  }
  if (blobs.empty()) {
    d.flags = kNoParticle;
    return d;
  }
  // A blob cut by the image's edge is something reaching into the view (a releaser's chuck, an arm) or
  // the particle entering it. When the track's size is not known yet (it has been seen only cut so far:
  // held by a releaser, say) and a whole blob is near the prediction as well, the whole one is taken: the
  // particle leaving the releaser, not the releaser leaving the view.
  auto cut_by_image_edge = [&](const Blob& b) {
    return region.x + b.box.x <= 0 || region.y + b.box.y <= 0 || region.x + b.box.x + b.box.width >= frame.cols ||
           region.y + b.box.y + b.box.height >= frame.rows;
  };
  double largest = 0, largest_whole = 0;
  for (const auto& b : blobs) {
    largest = std::max(largest, b.area);
    if (!cut_by_image_edge(b)) largest_whole = std::max(largest_whole, b.area);
  }
  // Noise specks are whole too: a whole blob is preferred only if it is not tiny beside the cut one (a
  // 4 mm bead beside its releaser's chuck is a tenth of its area or more; a speck of noise beside a
  // ball entering the view a hundredth).
  const bool prefer_whole = predicted && !expected_area && largest_whole >= 0.05 * largest && !thesis;
  auto score = [&](const Blob& b) {
    if (thesis) return -b.area;
    if (!predicted)  // the blob most like the track's particle, else the largest
      return expected_area && particle_sized(b.area, *expected_area) ? std::abs(std::log(b.area / *expected_area)) - 1e12
                                                                      : -b.area;
    cv::Point2d c(region.x + b.centre.x, region.y + b.centre.y);
    const bool candidate = expected_area  ? particle_sized(b.area, *expected_area)
                           : prefer_whole ? !cut_by_image_edge(b) && b.area >= 0.25 * largest_whole
                                          : b.area >= 0.25 * largest;
    return candidate ? cv::norm(c - *predicted) : 1e12 - b.area;
  };
  auto best = std::min_element(blobs.begin(), blobs.end(), [&](const Blob& a, const Blob& b) { return score(a) < score(b); });
  for (const auto& b : blobs)
    if (&b != &*best && b.area >= 0.5 * best->area && !thesis) d.flags |= kSecondParticle;

  d.found = true;
  auto levels = [&](const cv::Rect& outer, cv::Mat& frame_levels, cv::Mat& reference_levels) {
    const cv::Rect in_image(outer.x + region.x, outer.y + region.y, outer.width, outer.height);
    frame(in_image).convertTo(frame_levels, CV_32F, scale);
    background_(in_image).convertTo(reference_levels, CV_32F, grey_units(background_));
  };
  refine(*best, diff, region, thesis, levels, d);
  const cv::Rect box(region.x + best->box.x, region.y + best->box.y, best->box.width, best->box.height);
  if (box.x <= 0 || box.y <= 0 || box.x + box.width >= frame.cols || box.y + box.height >= frame.rows)
    d.flags |= kTouchesBorder;
  if (plate_y_ && d.bottom_px >= *plate_y_ - options_.plate_margin_px) d.flags |= kTouchesPlate;
  const int floor_row = plate_y_ && !thesis ? static_cast<int>(*plate_y_) : frame.rows;
  d.cut_by_window = (box.x <= region.x && region.x > 0) || (box.y <= region.y && region.y > 0) ||
                    (box.br().x >= region.br().x && region.br().x < frame.cols) ||
                    (box.br().y >= region.br().y && region.br().y < floor_row);
  return d;
}

}  // namespace cor::tracker

#pragma once
// Finding the particle in one frame: reference (background) subtraction, threshold, blob selection,
// hole filling, sub-pixel centroid. Pixel coordinates follow SPEC section 2: x right, y down, origin at
// the top-left corner of the top-left pixel, so a pixel's centre is at (i + 0.5, j + 0.5).
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

// Why a detection is not a clean free-flight position (bit flags).
enum DetectionFlag : unsigned {
  kNoParticle = 1u << 0,
  kTouchesPlate = 1u << 1,
  kTouchesBorder = 1u << 2,
  kSecondParticle = 1u << 3,
  kUnreadable = 1u << 4,
  kFitOutlier = 1u << 5,
  kInContact = 1u << 6,
  kInconsistent = 1u << 7,  // unlike the particle of the track: another size, or a jump no flight makes
};
std::string flags_text(unsigned flags);  // "touches_plate|second_particle", "" when clean

// What the particle is doing in a frame, from the whole trajectory (bounces.hpp).
enum class Phase {
  none,       // not seen, or before anything moves
  held,       // at rest before the release (held by a releaser, tweezers, a hand)
  flight,     // free flight
  contact,    // at a bounce
  rest,       // at rest after the motion
  after_end,  // after the motion ended (at rest, rolled or carried out of view, picked up, lost)
};
const char* phase_name(Phase phase);

struct Detection {
  long frame = 0;
  double t_s = 0;
  bool found = false;
  double x_px = 0, y_px = 0;   // sub-pixel centroid
  double area_px = 0;          // filled blob area
  double diameter_px = 0;      // from the blob's minor second moment: immune to motion blur
  double bottom_px = 0;        // lowest blob edge (image y of the bottom of its lowest pixel)
  // How far the blob reaches from its centroid, horizontally and vertically (the farther side): more
  // than a radius when something merged with the particle (its shadow), which the next window must hold.
  double reach_x_px = 0, reach_y_px = 0;
  double circularity = 0;
  double threshold = 0;        // grey levels actually used
  unsigned flags = 0;
  bool cut_by_window = false;  // the blob reaches the search window's edge: search again, wider
  double perspective_scale = 1;  // x_px, y_px were scaled by this about the principal point (bounces.hpp)
  Phase phase = Phase::none;
  // A free-flight position: seen cleanly, consistent with the track, not held, at rest or after the end.
  bool usable() const {
    return found && (flags & (kTouchesPlate | kTouchesBorder | kUnreadable | kInconsistent)) == 0 &&
           phase != Phase::held && phase != Phase::rest && phase != Phase::after_end;
  }
};

enum class DetectionMode {
  subtract_then_threshold,  // grey-level difference to the reference, then threshold (default)
  thesis,                   // the thesis's: binarize frame and reference, subtract the binaries
};

struct DetectOptions {
  DetectionMode mode = DetectionMode::subtract_then_threshold;
  std::optional<double> threshold;  // grey levels (8-bit units); empty: Otsu, at least 5 noise sigmas
  double min_area_px = 30;
  double min_circularity = 0.3;
  bool fill_holes = true;
  bool compensate_flicker = true;  // divide each frame by its light gain relative to the reference
  std::optional<double> plate_y_px;  // image row of the plate surface; empty: found or none
  std::optional<cv::Rect> roi;       // search only here (pixels; the plate is looked for here too)
  double plate_margin_px = 4.0;      // a blob this close to the plate counts as touching it
  // A whole frame is searched at 4x4-block resolution first. When that finds nothing, the search is
  // repeated at full resolution (for particles too small for the blocks) unless this is false: a quick
  // look for particles of at least 16 px across, with no whole-frame images made.
  bool full_resolution_fallback = true;
};

// Grey-level images in float, 8-bit units (a 16-bit frame is scaled by 255/full_scale).
cv::Mat to_float_grey(const cv::Mat& frame, double full_scale);

// The plate's surface: the strongest horizontal edge in the lower two thirds of the reference frame,
// or nothing when no edge stands out. `grey_units`: grey levels (8-bit units) per pixel value.
std::optional<double> find_plate_row(const cv::Mat& background, double grey_units = 1.0);

class Detector {
 public:
  // `background` (the reference) and the frames given to detect() are each either CV_32F in 8-bit grey
  // units or the source's raw CV_8U/CV_16U pixels with full scale `full_scale`; only the searched
  // region is converted. A raw reference is a quarter of the memory of a float one.
  Detector(cv::Mat background, DetectOptions options, double full_scale = 255.0);
  // `window`: search only there (empty: the whole frame). `predicted`: prefer the blob nearest to it.
  // `expected_area` (px, the track's particle): among blobs of about that size (a third to three times)
  // the nearest to the prediction is taken, so that a hand or a person in view does not take its place.
  Detection detect(const cv::Mat& frame, const std::optional<cv::Rect>& window = std::nullopt,
                   const std::optional<cv::Point2d>& predicted = std::nullopt,
                   std::optional<double> expected_area = std::nullopt) const;
  // The rows detect() reads for a search in `window` (empty: the whole frame): the window's rows, whole
  // (the light gain is sampled across them). A source may decode only these (FrameSource::read_rows).
  std::vector<cv::Range> rows_needed(const std::optional<cv::Rect>& window) const;
  std::optional<double> plate_y() const { return plate_y_; }
  const cv::Mat& background() const { return background_; }

 private:
  struct CoarseHit {
    cv::Rect window;      // where to look at full resolution
    bool second = false;  // another blob at least half as large is in view
  };
  static constexpr int kCoarse = 4;  // block size of the low-resolution whole-frame search
  std::optional<CoarseHit> coarse_search(const cv::Mat& frame, const cv::Rect& region,
                                         const std::optional<cv::Point2d>& predicted,
                                         std::optional<double> expected_area) const;
  cv::Rect search_region(const std::optional<cv::Rect>& window) const;
  cv::Mat region_as_float(const cv::Mat& frame, const cv::Rect& region) const;
  // Grey levels (8-bit units) per pixel value: 1 for float frames, 255 / full scale for raw ones.
  double grey_units(const cv::Mat& frame) const { return frame.depth() == CV_32F ? 1.0 : to_grey_units_; }
  double light_gain(const cv::Mat& frame, const cv::Rect& region) const;
  // The frame's pixel values to grey levels with its light gain removed (grey_units / light_gain).
  double frame_scale(const cv::Mat& frame, const cv::Rect& region) const {
    return grey_units(frame) / light_gain(frame, region);
  }
  // |frame * frame_scale - reference| over `region`, in grey levels.
  cv::Mat difference(const cv::Mat& frame, const cv::Rect& region, double frame_scale) const;
  double threshold_for(const cv::Mat& diff) const;
  // Whether a full-resolution search of `region` (no window) provably finds no blob, from one pass.
  bool nothing_to_find(const cv::Mat& frame, const cv::Rect& region) const;
  cv::Mat binary_thesis(const cv::Mat& frame, const cv::Rect& region) const;

  cv::Mat background_;
  DetectOptions options_;
  std::optional<double> plate_y_;
  double background_level_ = 0;  // Otsu level of the reference, for the thesis mode
  cv::Mat background_coarse_;     // the reference's kCoarse x kCoarse block means
  double to_grey_units_ = 1.0;    // 255 / full scale of raw frames
};

}  // namespace cor::tracker

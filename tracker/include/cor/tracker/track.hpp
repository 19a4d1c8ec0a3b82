#pragma once
// The measurement pipeline (SPEC section 3): frames -> detections -> trajectory -> bounces with COR.
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cor/tracker/bounces.hpp"
#include "cor/tracker/detect.hpp"
#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

// automatic: the first frame, unless a particle shows in it; then the per-pixel median of frames, or
// (when the particle stays within its own size) the first frame's row medians.
enum class BackgroundKind { automatic, first_frame, median, row_median, file };
enum class ScaleFrom { automatic, given, diameter, gravity };
enum class VelocityMethod { ballistic_fit, finite_difference };

// Radial lens distortion, removed from the measured centroids. With k1 alone (OpenCV's model,
// x_d = x_u (1 + k1 r^2), r normalised by the focal length, taken as the image width, about the image
// centre), or an OpenCV calibration file (camera_matrix, distortion_coefficients).
struct LensOptions {
  double k1 = 0;
  std::filesystem::path calibration_file;
  bool active() const { return k1 != 0 || !calibration_file.empty(); }
};

struct TrackOptions {
  std::optional<double> fps;  // required unless the source knows it
  BackgroundKind background = BackgroundKind::automatic;
  int median_frames = 25;
  bool colour_channel = true;  // colour frames: the channel chosen by the particle's colour (else grey)
  // Quarter turns (clockwise, 0-3) of the frames before tracking, so that the fall is down the rows (a
  // camera on its side or upside down). Empty: automatic, from the direction the particle falls in.
  std::optional<int> quarter_turns_cw;
  // Only frames first..end-1 of the source (indices, not frame numbers), when set.
  std::optional<std::pair<size_t, size_t>> frames;
  LensOptions lens;
  // When `lens` is not given: a radial distortion k1 estimated from the free flights' curvature, applied
  // when it makes them significantly more ballistic (lens_estimate.hpp).
  bool estimate_distortion = true;
  std::filesystem::path background_file;
  DetectOptions detect;
  VelocityMethod velocity = VelocityMethod::ballistic_fit;
  std::optional<double> mm_per_px;
  std::optional<double> diameter_mm;
  ScaleFrom scale_from = ScaleFrom::automatic;  // given, else diameter, else gravity
  bool accel_fixed_to_g = false;                // needs a scale that is not the gravity one
  double gravity_mps2 = 9.81;
  int min_fit_points = 5;
  bool search_window = true;  // after a detection, look only around the predicted position
  int threads = 0;            // workers tracking runs of frames in parallel; 0: one per core
  std::function<void(size_t done, size_t total)> progress;  // called from the calling thread

  // The thesis's procedure: binarize, subtract, finite differences.
  static TrackOptions thesis_mode(TrackOptions base);
};

struct ScaleEstimate {
  std::optional<double> given_mm_per_px;
  std::optional<double> diameter_mm_per_px;
  std::optional<double> gravity_mm_per_px, gravity_std_mm_per_px;
  double used_mm_per_px = 0;
  std::string used_from;  // "given", "diameter", "gravity", or "none" (speeds in px/s then)
};

// A bounce in SI units (speeds positive, m/s).
struct Bounce {
  int index = 0;
  bool measured = false;
  std::string flags;
  double t_impact_s = 0;
  double contact_duration_s = std::numeric_limits<double>::quiet_NaN();  // never negative; NaN: not resolved
  double contact_gap_s = std::numeric_limits<double>::quiet_NaN();       // the contact lasted less than this
  std::string contact_note;                                              // why the duration is NaN
  double max_approach_m = std::numeric_limits<double>::quiet_NaN();      // of the centre, beyond the touch
  double peak_decel_mps2 = std::numeric_limits<double>::quiet_NaN();
  double v_impact_mps = 0, v_rebound_mps = 0, v_impact_std_mps = 0, v_rebound_std_mps = 0;
  double cor = 0, cor_std = 0;
  double vx_impact_mps = 0, vx_rebound_mps = 0, impact_angle_deg = 0, rebound_angle_deg = 0;
  int frames_before = 0, frames_after = 0;
  double contact_y_px = 0, contact_y_std_px = 0;  // the centre's image row at contact, from the bounce fit
};

struct TrackResult {
  std::string source;
  double fps = 0;
  size_t frames_read = 0;
  size_t full_frame_searches = 0;  // frames where the window around the prediction was not enough
  std::vector<Detection> detections;
  TrajectoryAnalysis analysis;
  std::vector<Bounce> bounces;
  ScaleEstimate scale;
  std::optional<double> plate_y_px;
  cv::Size image_size;  // of the frames as tracked (turned, when they were)
  std::vector<std::string> warnings;
  nlohmann::json settings;
  double wall_s = 0;
};

// A source given as non-const has its channel mix chosen first (colour recordings: choose_channel).
TrackResult track(FrameSource& source, const TrackOptions& options);
TrackResult track(const FrameSource& source, const TrackOptions& options);

// Every setting that changes a result, as recorded in summary.json.
nlohmann::json settings_json(const TrackOptions& options, double fps);

// trajectory.csv, bounces.csv, summary.json, trajectory.png in `out`, each written atomically.
void write_track_outputs(const TrackResult& result, const std::filesystem::path& out);
// overlay.png: for each fitted bounce, the frames around the contact with the detected outline (green:
// used in the fits, orange: not), its centre, and the fitted contact point (red) drawn on them.
void write_overlay(const FrameSource& source, const TrackResult& result, const std::filesystem::path& file);
// The readable table for a terminal.
std::string bounce_table(const TrackResult& result);

}  // namespace cor::tracker

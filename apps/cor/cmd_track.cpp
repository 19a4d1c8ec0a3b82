// cor track SOURCE: COR of every bounce in a drop-test recording.
#include <CLI/CLI.hpp>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "cor/common/files.hpp"

#include "cor/common/error.hpp"
#include "cor/common/progress.hpp"
#include "cor/tracker/track.hpp"

namespace {
struct TrackArgs {
  std::string source, out, truth;
  cor::tracker::TrackOptions options;
  double fps = 0, mm_per_px = 0, diameter_mm = 0, plate_y = -1;
  std::string threshold = "otsu", background = "auto", mode = "subtract", scale_from = "auto", accel = "free";
  std::string roi, frames, channel = "auto", calibration, rotate = "auto";
  std::optional<double> k1;  // given (even 0): no estimate from the flights
  bool no_window = false, quiet = false, overlay = false;
};

// A number given as text on the command line; the error names the flag and the text.
double number_of(const std::string& text, const std::string& option) {
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(value))
    throw cor::UsageError(option + " '" + text + "': not a number");
  return value;
}

// "X,Y,W,H" in pixels.
cv::Rect parse_roi(const std::string& text) {
  std::vector<int> v;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = std::min(text.find(',', start), text.size());
    const double x = number_of(text.substr(start, comma - start), "--roi");
    if (x != std::floor(x)) throw cor::UsageError("--roi '" + text + "': whole pixels expected");
    v.push_back(static_cast<int>(x));
    start = comma + 1;
  }
  if (v.size() != 4 || v[2] <= 0 || v[3] <= 0 || v[0] < 0 || v[1] < 0)
    throw cor::UsageError("--roi '" + text + "': expected X,Y,W,H with X, Y >= 0 and W, H > 0");
  return {v[0], v[1], v[2], v[3]};
}

// "A:B" (frame indices, B excluded; either may be left out).
std::pair<size_t, size_t> parse_frames(const std::string& text) {
  const size_t colon = text.find(':');
  if (colon == std::string::npos) throw cor::UsageError("--frames '" + text + "': expected A:B (B excluded)");
  const std::string a = text.substr(0, colon), b = text.substr(colon + 1);
  const double first = a.empty() ? 0 : number_of(a, "--frames"), end = b.empty() ? 1e18 : number_of(b, "--frames");
  if (first < 0 || end <= first || first != std::floor(first) || (end < 1e18 && end != std::floor(end)))
    throw cor::UsageError("--frames '" + text + "': expected whole frame indices A < B");
  return {static_cast<size_t>(first), end >= 1e18 ? std::numeric_limits<size_t>::max() : static_cast<size_t>(end)};
}

template <typename T>
T pick(const std::string& value, const std::string& option, std::initializer_list<std::pair<const char*, T>> choices) {
  std::string known;
  for (auto& [name, v] : choices) {
    if (value == name) return v;
    known += (known.empty() ? "" : ", ") + std::string(name);
  }
  throw cor::UsageError(option + " '" + value + "': expected one of " + known);
}

cor::tracker::TrackOptions resolve(TrackArgs& a) {
  using namespace cor::tracker;
  TrackOptions o = a.options;
  if (a.fps > 0) o.fps = a.fps;
  if (a.mm_per_px > 0) o.mm_per_px = a.mm_per_px;
  if (a.diameter_mm > 0) o.diameter_mm = a.diameter_mm;
  if (a.plate_y >= 0) o.detect.plate_y_px = a.plate_y;
  if (a.threshold != "otsu") o.detect.threshold = number_of(a.threshold, "--threshold");
  if (!a.roi.empty()) o.detect.roi = parse_roi(a.roi);
  if (!a.frames.empty()) o.frames = parse_frames(a.frames);
  o.colour_channel = pick<bool>(a.channel, "--channel", {{"auto", true}, {"grey", false}});
  if (a.rotate != "auto")
    o.quarter_turns_cw = pick<int>(a.rotate, "--rotate", {{"0", 0}, {"90", 1}, {"180", 2}, {"270", 3}});
  if (a.k1) o.lens.k1 = *a.k1, o.estimate_distortion = false;
  o.lens.calibration_file = a.calibration;
  if (a.background.rfind("median", 0) == 0) {
    o.background = BackgroundKind::median;
    if (a.background.size() > 7 && a.background[6] == ':') {
      const double n = number_of(a.background.substr(7), "--background median:N");
      if (n < 3 || n != std::floor(n) || n > 1000) throw cor::UsageError("--background median:N: N must be a whole number in 3..1000");
      o.median_frames = static_cast<int>(n);
    }
  } else if (a.background == "first") {
    o.background = BackgroundKind::first_frame;
  } else if (a.background == "rows") {
    o.background = BackgroundKind::row_median;
  } else if (a.background != "auto") {
    o.background = BackgroundKind::file;
    o.background_file = a.background;
  }
  o.scale_from = pick<ScaleFrom>(a.scale_from, "--scale-from",
                                 {{"auto", ScaleFrom::automatic}, {"given", ScaleFrom::given},
                                  {"diameter", ScaleFrom::diameter}, {"gravity", ScaleFrom::gravity}});
  o.accel_fixed_to_g = pick<bool>(a.accel, "--accel", {{"free", false}, {"g", true}});
  o.search_window = !a.no_window;
  if (pick<bool>(a.mode, "--mode", {{"subtract", false}, {"thesis", true}})) o = TrackOptions::thesis_mode(o);
  return o;
}

// Errors against a synthetic drop test's truth.json (cor synth), matched by impact time.
std::string compare_with_truth(const cor::tracker::TrackResult& result, const std::string& truth_path) {
  nlohmann::json truth;
  try {
    truth = nlohmann::json::parse(cor::read_text_file(truth_path));
  } catch (const nlohmann::json::exception& e) {
    throw cor::Error(truth_path + ": not a truth.json: " + e.what());
  }
  std::string text = "against the truth in " + truth_path + ":\n";
  char line[200];
  for (const auto& t : truth.at("bounces")) {
    const double t_impact = t.at("t_impact_s"), cor = t.at("cor"), v = t.at("v_impact_mps");
    const cor::tracker::Bounce* match = nullptr;
    for (const auto& b : result.bounces)
      if (b.measured && std::abs(b.t_impact_s - t_impact) < 2 / result.fps) match = &b;
    if (!match) {
      std::snprintf(line, sizeof line, "  true bounce at %.5f s (COR %.4f): not measured\n", t_impact, cor);
    } else {
      std::snprintf(line, sizeof line, "  bounce %d: COR %.5f vs true %.5f (error %+.5f), v_impact error %+.3f%%\n",
                    match->index, match->cor, cor, match->cor - cor, 100 * (match->v_impact_mps / v - 1));
    }
    text += line;
  }
  return text;
}

// The library names its settings; the user knows them by their flags.
[[noreturn]] void rethrow_as_flag(const cor::SettingError& e) {
  static const std::pair<const char*, const char*> flags[] = {
      {"fps", "--fps"}, {"mm_per_px", "--mm-per-px"}, {"diameter_mm", "--diameter-mm"},
      {"min_fit_points", "--min-fit-points"}, {"scale_from", "--scale-from"}, {"accel_fixed_to_g", "--accel g"},
      {"detect.plate_y_px", "--plate-y"}, {"detect.roi", "--roi"}, {"frames", "--frames"},
      {"lens.calibration_file", "--calibration"}, {"quarter_turns_cw", "--rotate"}};
  for (auto [setting, flag] : flags)
    if (e.setting == setting) throw cor::UsageError(std::string(flag) + ": " + e.reason);
  throw cor::UsageError(e.what());
}

void run_track(TrackArgs& args) {
  auto options = resolve(args);
  auto source = cor::tracker::open_source(args.source);
  cor::Progress progress("track", source->size(), !args.quiet);
  options.progress = [&](size_t done, size_t) { progress.update(done); };
  cor::tracker::TrackResult result;
  try {
    result = cor::tracker::track(*source, options);
  } catch (const cor::SettingError& e) {
    rethrow_as_flag(e);
  }
  progress.finish();
  cor::tracker::write_track_outputs(result, args.out);
  if (args.overlay) cor::tracker::write_overlay(*source, result, std::filesystem::path(args.out) / "overlay.png");
  std::fputs(cor::tracker::bounce_table(result).c_str(), stdout);
  std::printf("outputs in %s (trajectory.csv, bounces.csv, summary.json, trajectory.png)\n", args.out.c_str());
  if (!args.truth.empty()) std::fputs(compare_with_truth(result, args.truth).c_str(), stdout);
  size_t measured = 0;
  for (const auto& b : result.bounces) measured += b.measured;
  if (result.bounces.empty()) throw cor::Error(args.source + ": the particle never bounces in view: no COR");
  if (measured == 0) throw cor::Error(args.source + ": no bounce could be measured (see the flags in bounces.csv)");
}
}  // namespace

void register_track(CLI::App& app) {
  auto args = std::make_shared<TrackArgs>();
  auto& o = args->options;
  auto* cmd = app.add_subcommand("track", "Track a particle in drop-test frames: impact/rebound velocity and COR of every bounce");
  cmd->add_option("source", args->source, "Folder of frames (PNG, BMP, TIFF 8/16-bit, JPEG; ordered by the number in the name), "
                  "a Photron .cih/.cihx (+ .mraw), a video file, or a multi-page TIFF")
      ->required();
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--fps", args->fps, "Frame rate (frames per second)")->check(CLI::PositiveNumber);
  cmd->add_option("--mm-per-px", args->mm_per_px, "Scale, if known")->check(CLI::PositiveNumber);
  cmd->add_option("--diameter-mm", args->diameter_mm, "Particle diameter: gives a scale from the blob")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--scale-from", args->scale_from, "Scale used for speeds: auto (given, else diameter, else gravity), "
                  "given, diameter, gravity")->capture_default_str();
  cmd->add_option("--accel", args->accel, "Ballistic fits' acceleration: free, or g (fixed, needs a scale)")
      ->capture_default_str();
  cmd->add_option("--background", args->background, "Reference frame: auto (first, or the median if the first shows the particle), first, median[:N] (per-pixel median of N frames), "
                  "rows (first frame's row medians), or an image file")->capture_default_str();
  cmd->add_option("--threshold", args->threshold, "Threshold on the difference, grey levels (8-bit units), or otsu")
      ->capture_default_str();
  cmd->add_option("--mode", args->mode, "subtract (grey-level difference, ballistic fits) or thesis (binarize, "
                  "subtract, finite differences)")->capture_default_str();
  cmd->add_option("--plate-y", args->plate_y, "Image row of the plate surface (default: found in the reference)");
  cmd->add_option("--min-area", o.detect.min_area_px, "Smallest blob, px")->capture_default_str();
  cmd->add_option("--min-circularity", o.detect.min_circularity, "Least blob circularity 4 pi A / P^2")->capture_default_str();
  cmd->add_option("--min-fit-points", o.min_fit_points, "Least clean frames for a flight's fit")->capture_default_str();
  cmd->add_option("--gravity", o.gravity_mps2, "Local gravity, m/s^2")->capture_default_str();
  cmd->add_option("--threads", o.threads, "Threads tracking runs of frames in parallel (0: one per core)")->capture_default_str();
  cmd->add_option("--truth", args->truth, "A truth.json from cor synth: print the errors against it");
  cmd->add_option("--roi", args->roi, "Search only this region, X,Y,W,H in pixels");
  cmd->add_option("--frames", args->frames, "Track only frames A:B (indices from 0, B excluded; A: or :B)");
  cmd->add_option("--channel", args->channel, "Colour recordings: auto (the particle's colour when it stands out, "
                  "shadows do not) or grey")->capture_default_str();
  cmd->add_option("--rotate", args->rotate, "Turn the frames clockwise by 0, 90, 180 or 270 deg before tracking, so "
                  "that the fall is down the image; auto: turned when the particle falls toward a side or the top "
                  "(a camera on its side or upside down) and the turned frames measure more bounces")->capture_default_str();
  cmd->add_option("--distortion-k1", args->k1, "Radial lens distortion k1 (OpenCV model, r normalised by a focal "
                  "length equal to the image width, about the image centre); not given: estimated from the flights' "
                  "curvature and removed when significant (0: none)");
  cmd->add_option("--calibration", args->calibration, "OpenCV camera calibration file (camera_matrix, "
                  "distortion_coefficients): distortion removed from the positions");
  cmd->add_flag("--overlay", args->overlay, "Also write overlay.png: the frames around each bounce with the "
               "detected outline, centre and fitted contact drawn on them");
  cmd->add_flag("--no-window", args->no_window, "Search the whole frame every time");
  cmd->add_flag("--quiet", args->quiet, "No progress display");
  cmd->callback([args] { run_track(*args); });
}

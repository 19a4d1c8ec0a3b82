// Accuracy of `cor track` against known truth: renders drop tests over the conditions of issue 2's
// "How good" (impact 1-5.5 m/s, COR 0.5-0.95, 4 mm bead at 0.08-0.1 mm/px, 4000 fps, exposure
// 1/10000-1/5000 s, noise 3-8 grey levels, flicker up to 5%, back- and front-lit), tracks each with the
// default pipeline and with the thesis's mode, and prints the errors per condition.
//   bench_track_accuracy [--keep DIR]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;

namespace {
struct Case {
  std::string name;
  SynthPhysics physics;
  SynthCamera camera;
  TrackOptions options;
};

Case make_case(std::string name, double height_m, std::string cor, double mm_per_px, double exposure_s, double noise,
               double flicker) {
  Case c;
  c.name = std::move(name);
  c.physics.drop_height_m = height_m;
  c.physics.cor = CorLaw::parse(cor);
  c.camera.mm_per_px = mm_per_px;
  c.camera.exposure_s = exposure_s;
  c.camera.noise_sigma = noise;
  c.camera.flicker = flicker;
  c.camera.width = 320;
  c.camera.format = "bmp";
  // Frames from three blank ones before entry to `after_s` past the first impact.
  const double after_s = 0.03, g = 9.81;
  const double view_top_m = (c.camera.height - c.camera.plate_rows) * mm_per_px / 1000;
  const double t_enter = std::sqrt(2 * std::max(0.0, height_m - view_top_m) / g) - 3 / c.camera.fps;
  c.camera.frames = static_cast<int>((std::sqrt(2 * height_m / g) - std::max(0.0, t_enter) + after_s) * c.camera.fps);
  return c;
}

std::vector<Case> conditions() {
  std::vector<Case> cases;
  cases.push_back(make_case("back-lit 1.4 m/s e0.8 noise3", 0.10, "0.8", 0.09, 1e-4, 3, 0));
  cases.push_back(make_case("back-lit 5.4 m/s e0.6 exp1/5000", 1.50, "0.6", 0.09, 2e-4, 3, 0));
  cases.push_back(make_case("back-lit 3.1 m/s e0.9 noise8 flicker5% vignette", 0.50, "0.9", 0.10, 1e-4, 8, 0.05));
  cases.back().camera.vignetting = 0.3;
  cases.push_back(make_case("front-lit 2.4 m/s e0.7 noise5 0.08mm/px", 0.30, "0.7", 0.08, 1.5e-4, 5, 0.02));
  cases.back().camera.front_lit = true;
  cases.push_back(make_case("transparent 2.0 m/s e0.95 0.1mm/px", 0.20, "0.95", 0.10, 1e-4, 4, 0.02));
  cases.back().camera.transparent = true;
  cases.push_back(make_case("oblique 3 bounces e0.9 (vx 0.05)", 0.06, "0.9", 0.09, 1e-4, 4, 0.03));
  cases.back().physics.vx_mps = 0.05;
  cases.back().physics.tangential_factor = 0.8;
  cases.back().camera.width = 448;
  cases.back().camera.frames = 1750;
  cases.push_back(make_case("16-bit TIFF 1.7 m/s e0.75", 0.15, "0.75", 0.09, 1e-4, 5, 0.02));
  cases.back().camera.format = "tiff";
  cases.push_back(make_case("no blank frame 1.0 m/s e0.85", 0.05, "0.85", 0.09, 1e-4, 4, 0.02));
  cases.back().camera.start_s = 0;
  cases.back().camera.frames = 560;
  cases.push_back(make_case("logistic law 4.0 m/s, noise6", 0.80, "logistic:1,0.55,2.4,2.1", 0.09, 2e-4, 6, 0.03));
  cases.push_back(make_case("air drag 5.4 m/s e0.5", 1.50, "0.5", 0.10, 1e-4, 4, 0.02));
  cases.back().physics.air_drag = true;
  for (auto& c : cases) c.options.fps = c.camera.fps, c.options.mm_per_px = c.camera.mm_per_px;
  return cases;
}

struct Errors {
  std::vector<double> cor, v_rel;
  int matched = 0;
};

Errors compare(const TrackResult& r, const SynthTruth& truth, double fps) {
  Errors e;
  for (const auto& t : truth.bounces) {
    const Bounce* best = nullptr;
    for (const auto& b : r.bounces)
      if (b.measured && std::abs(b.t_impact_s - t.t_s) < 2.0 / fps &&
          (!best || std::abs(b.t_impact_s - t.t_s) < std::abs(best->t_impact_s - t.t_s)))
        best = &b;
    if (!best) continue;
    ++e.matched;
    e.cor.push_back(std::abs(best->cor - t.cor));
    e.v_rel.push_back(std::abs(best->v_impact_mps / t.v_impact_mps - 1));
  }
  return e;
}

double max_of(const std::vector<double>& v) { return v.empty() ? NAN : *std::max_element(v.begin(), v.end()); }
double median_of(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Truth bounces whose flights on both sides are in view long enough to be measured at all.
int measurable(const SynthTruth& truth, const SynthCamera& cam) {
  int n = 0;
  for (size_t i = 0; i < truth.bounces.size(); ++i) {
    double t = truth.bounces[i].t_s;
    int before = 0, after = 0;
    for (const auto& f : truth.frames) {
      if (!f.in_view) continue;
      double gap = std::abs(f.t_s - t);
      if (gap < 1.5 / cam.fps) continue;
      double next = i + 1 < truth.bounces.size() ? truth.bounces[i + 1].t_s : 1e9;
      double prev = i > 0 ? truth.bounces[i - 1].t_s : -1e9;
      if (f.t_s < t && f.t_s > prev) ++before;
      if (f.t_s > t && f.t_s < next) ++after;
    }
    n += before >= 8 && after >= 8;
  }
  return n;
}
}  // namespace

int main(int argc, char** argv) {
  fs::path keep;
  if (argc == 3 && std::string(argv[1]) == "--keep") keep = argv[2];
  fs::path root = keep.empty() ? fs::temp_directory_path() / "cor_track_accuracy" : keep;
  std::printf("| condition | bounces measured / in view | max abs COR err | median abs COR err | max v_impact err | "
              "gravity scale err | thesis mode: max abs COR err | median | max v_impact err |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  std::vector<double> all_cor, all_v;
  int all_matched = 0, all_truth = 0;
  double worst_scale = 0;
  for (auto& c : conditions()) {
    std::string folder = c.name;
    std::replace_if(folder.begin(), folder.end(), [](char ch) { return ch == ' ' || ch == '%' || ch == '/'; }, '_');
    fs::path dir = root / folder;
    fs::remove_all(dir);
    SynthTruth truth = render_drop_test(c.physics, c.camera, dir);
    FolderSource source(dir);
    auto started = std::chrono::steady_clock::now();
    TrackResult ours = track(source, c.options);
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    TrackResult thesis = track(source, TrackOptions::thesis_mode(c.options));
    Errors e = compare(ours, truth, c.camera.fps), et = compare(thesis, truth, c.camera.fps);
    int in_view = measurable(truth, c.camera);
    double scale_err = ours.scale.gravity_mm_per_px ? *ours.scale.gravity_mm_per_px / c.camera.mm_per_px - 1 : NAN;
    std::printf("| %s | %d / %d | %.5f | %.5f | %.4f%% | %+.3f%% | %.4f | %.4f | %.1f%% |\n", c.name.c_str(), e.matched,
                in_view, max_of(e.cor), median_of(e.cor), 100 * max_of(e.v_rel), 100 * scale_err, max_of(et.cor),
                median_of(et.cor), 100 * max_of(et.v_rel));
    std::fflush(stdout);
    all_cor.insert(all_cor.end(), e.cor.begin(), e.cor.end());
    all_v.insert(all_v.end(), e.v_rel.begin(), e.v_rel.end());
    all_matched += e.matched;
    all_truth += in_view;
    worst_scale = std::max(worst_scale, std::abs(scale_err));
    std::fprintf(stderr, "  %s: %zu frames tracked in %.2f s\n", c.name.c_str(), source.size(), wall);
    if (keep.empty()) fs::remove_all(dir);
  }
  std::printf("\nall: %d / %d bounces measured; max |COR err| %.5f, median %.5f; max |v_impact err| %.4f%%; "
              "worst gravity-scale err %.3f%%\n",
              all_matched, all_truth, max_of(all_cor), median_of(all_cor), 100 * max_of(all_v), 100 * worst_scale);
  return 0;
}

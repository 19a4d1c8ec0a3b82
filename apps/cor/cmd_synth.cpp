// cor synth: renders a synthetic drop test with known truth (frames + truth.json).
#include <CLI/CLI.hpp>
#include <cstdio>

#include "cor/common/error.hpp"
#include "cor/common/progress.hpp"
#include "cor/tracker/synth.hpp"

namespace {
struct SynthArgs {
  cor::tracker::SynthPhysics physics;
  cor::tracker::SynthCamera camera;
  std::string cor = "0.9";
  std::string out;
  double diameter_mm = 4.0;
  bool quiet = false;
};

void run_synth(const SynthArgs& args) {
  auto physics = args.physics;
  physics.diameter_m = args.diameter_mm / 1000;
  physics.cor = cor::tracker::CorLaw::parse(args.cor);
  cor::Progress progress("synth", args.camera.frames > 0 ? args.camera.frames : 0, !args.quiet);
  auto truth = cor::tracker::render_drop_test(physics, args.camera, args.out, [&](size_t done, size_t total) {
    (void)total;
    progress.update(done);
  });
  progress.finish();
  std::printf("wrote %zu frames and truth.json to %s\n", truth.frames.size(), args.out.c_str());
  for (size_t i = 0; i < truth.bounces.size(); ++i) {
    const auto& b = truth.bounces[i];
    std::printf("  bounce %zu at t = %.6f s: v_impact %.4f m/s, v_rebound %.4f m/s, COR %.4f\n", i + 1, b.t_s,
                b.v_impact_mps, b.v_rebound_mps, b.cor);
  }
}
}  // namespace

void register_synth(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  auto* cmd = app.add_subcommand("synth", "Render a synthetic drop test with known truth (frames + truth.json)");
  cmd->add_option("--out", args->out, "Folder for the frames and truth.json")->required();
  auto& p = args->physics;
  auto& c = args->camera;
  cmd->add_option("--diameter-mm", args->diameter_mm, "Sphere diameter")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--density", p.density_kg_m3, "Sphere density, kg/m^3")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--height-m", p.drop_height_m, "Drop height: sphere bottom above the plate at release")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--cor", args->cor, "COR: a constant, logistic:C1,C2,C3,C4 (Eq. 64 form) or points:v1:e1,v2:e2,...")
      ->capture_default_str();
  cmd->add_option("--vx", p.vx_mps, "Horizontal velocity at release, m/s (an oblique drop)")->capture_default_str();
  cmd->add_option("--x-release-mm", p.x_release_m, "Horizontal release position from the image centre, mm")
      ->transform([](std::string s) { return std::to_string(std::stod(s) / 1000); });
  cmd->add_option("--tangential-factor", p.tangential_factor, "Horizontal velocity kept at each impact")->capture_default_str();
  cmd->add_flag("--air-drag", p.air_drag, "Quadratic air drag (Cd 0.47, air 1.2 kg/m^3)");
  cmd->add_option("--fps", c.fps, "Frame rate")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--width", c.width, "Image width, px")->capture_default_str();
  cmd->add_option("--height", c.height, "Image height, px")->capture_default_str();
  cmd->add_option("--mm-per-px", c.mm_per_px, "Scale")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--exposure-s", c.exposure_s, "Exposure time (motion blur)")->capture_default_str();
  cmd->add_flag("--front-lit", c.front_lit, "Bright particle on a dark background (default: back-lit)");
  cmd->add_flag("--transparent", c.transparent, "A glass bead imaging with a bright centre (back-lit)");
  cmd->add_option("--vignetting", c.vignetting, "Relative light fall-off at the corners")->capture_default_str();
  cmd->add_option("--flicker", c.flicker, "Per-frame light gain varies uniformly by +-this fraction")->capture_default_str();
  cmd->add_option("--noise", c.noise_sigma, "Sensor noise sigma, grey levels (8-bit units)")->capture_default_str();
  cmd->add_option("--plate-rows", c.plate_rows, "Height of the plate band at the bottom, px (0: none)")->capture_default_str();
  cmd->add_option("--frames", c.frames, "Number of frames (0: until the sphere rests, at most 4000)")->capture_default_str();
  cmd->add_option("--start-s", c.start_s, "Time of frame 0 after release (<0: three blank frames before entry)")
      ->capture_default_str();
  cmd->add_option("--format", c.format, "png, bmp, jpg (8-bit) or tiff (16-bit)")->capture_default_str();
  cmd->add_option("--seed", c.seed, "Random seed")->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "No progress display");
  cmd->callback([args] { run_synth(*args); });
}

#pragma once
// A synthetic drop test with known truth: physics of a sphere bouncing on a plate, and a camera that
// renders it the way a high-speed camera would (exposure blur, lighting, vignetting, flicker, noise).
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace cor::tracker {

// COR as a function of the normal impact speed (m/s).
struct CorLaw {
  enum class Kind { constant, logistic, points } kind = Kind::constant;
  double constant = 0.9;
  // e0(v) = (C1 - C2)/(1 + (v/C3)^C4) + C2 (the thesis's Eq. 64 form).
  double c1 = 1.0, c2 = 0.8, c3 = 1.0, c4 = 2.0;
  // Piecewise linear in v, held constant beyond the ends.
  std::vector<std::pair<double, double>> points;

  double operator()(double v_mps) const;
  std::string describe() const;
  // "0.9", "logistic:C1,C2,C3,C4" or "points:v1:e1,v2:e2,..."
  static CorLaw parse(const std::string& text);
};

struct SynthPhysics {
  double diameter_m = 0.004;
  double density_kg_m3 = 2500;
  double drop_height_m = 0.05;  // sphere's bottom above the plate at release
  double vx_mps = 0.0;          // horizontal velocity at release
  double x_release_m = 0.0;     // horizontal position at release, from the image centre
  double tangential_factor = 1.0;
  CorLaw cor;
  double gravity_mps2 = 9.81;
  bool air_drag = false;  // quadratic drag, Cd = 0.47, air 1.2 kg/m^3
  double min_rebound_mps = 0.05;  // below this the sphere comes to rest
};

struct SynthCamera {
  double fps = 4000;
  int width = 1152, height = 864;
  double mm_per_px = 0.09;
  double exposure_s = 1.0 / 10000;
  bool front_lit = false;    // default back-lit: dark particle on a bright background
  bool transparent = false;  // a glass bead that images with a bright centre
  double vignetting = 0.0;   // relative fall-off of the light at the image corners
  double flicker = 0.0;      // per-frame light gain uniform in [1 - f, 1 + f]
  double noise_sigma = 3.0;  // grey levels (8-bit units)
  int plate_rows = 60;       // the plate as a band at the bottom; 0: no plate in view
  int frames = 0;            // 0: until the sphere rests or leaves, at most 4000 frames
  double start_s = -1;       // time of frame 0 after release; <0: a few blank frames before entry
  std::string format = "png";  // png, bmp, jpg (8-bit) or tiff (16-bit)
  unsigned seed = 1;
};

struct TruthBounce {
  double t_s, v_impact_mps, v_rebound_mps, cor, vx_impact_mps, vx_rebound_mps;
};

struct TruthFrame {
  long frame;
  double t_s, x_px, y_px;
  bool in_view;
};

struct SynthTruth {
  std::vector<TruthBounce> bounces;
  std::vector<TruthFrame> frames;
  double plate_y_px;
  double release_t_s;  // negative: released before frame 0
  nlohmann::json to_json(const SynthPhysics&, const SynthCamera&) const;
};

// The sphere's motion from release: times relative to release.
class DropTrajectory {
 public:
  explicit DropTrajectory(const SynthPhysics& physics, double until_s);
  // Centre position (x horizontal, z up from the plate surface) and velocity at time t after release.
  cv::Vec4d state_at(double t) const;  // x, z, vx, vz
  const std::vector<TruthBounce>& bounces() const { return bounces_; }
  double rest_time() const { return rest_time_; }

 private:
  struct Sample {
    double t;
    cv::Vec4d s;
  };
  std::vector<Sample> samples_;
  std::vector<TruthBounce> bounces_;
  double rest_time_ = -1;
  double radius_;
  double gravity_;
};

// Renders the frames into `folder` (frame_00000.<ext>, ...) and writes `truth.json`; returns the truth.
// `progress` is called with the number of frames done.
SynthTruth render_drop_test(const SynthPhysics& physics, const SynthCamera& camera,
                            const std::filesystem::path& folder,
                            const std::function<void(size_t, size_t)>& progress = {});

}  // namespace cor::tracker

#include "cor/tracker/synth.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <opencv2/imgcodecs.hpp>  // flags only
#include <mutex>
#include <thread>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/image_io.hpp"
#include "cor/common/strings.hpp"

namespace cor::tracker {

double CorLaw::operator()(double v) const {
  switch (kind) {
    case Kind::constant:
      return constant;
    case Kind::logistic:
      return (c1 - c2) / (1.0 + std::pow(v / c3, c4)) + c2;
    case Kind::points: {
      if (v <= points.front().first) return points.front().second;
      if (v >= points.back().first) return points.back().second;
      auto hi = std::upper_bound(points.begin(), points.end(), v,
                                 [](double value, const auto& p) { return value < p.first; });
      auto lo = hi - 1;
      double w = (v - lo->first) / (hi->first - lo->first);
      return lo->second + w * (hi->second - lo->second);
    }
  }
  return constant;
}

std::string CorLaw::describe() const {
  switch (kind) {
    case Kind::constant:
      return format_double(constant);
    case Kind::logistic:
      return "logistic:" + format_double(c1) + "," + format_double(c2) + "," + format_double(c3) + "," +
             format_double(c4);
    case Kind::points: {
      std::string s = "points:";
      for (size_t i = 0; i < points.size(); ++i)
        s += (i ? "," : "") + format_double(points[i].first) + ":" + format_double(points[i].second);
      return s;
    }
  }
  return {};
}

namespace {
void check_cor_value(double e, const std::string& text) {
  if (!(e > 0 && e <= 1)) throw UsageError("--cor " + text + ": a COR must be in (0, 1]");
}
}  // namespace

CorLaw CorLaw::parse(const std::string& text) {
  CorLaw law;
  if (text.rfind("logistic:", 0) == 0) {
    auto c = parse_double_list(text.substr(9), "--cor logistic coefficients");
    if (c.size() != 4) throw UsageError("--cor logistic:C1,C2,C3,C4 needs four numbers");
    law.kind = Kind::logistic;
    law.c1 = c[0], law.c2 = c[1], law.c3 = c[2], law.c4 = c[3];
    if (!(law.c3 > 0 && law.c4 > 0)) throw UsageError("--cor logistic: C3 and C4 must be > 0");
    check_cor_value(law.c1, text);
    check_cor_value(law.c2, text);
  } else if (text.rfind("points:", 0) == 0) {
    law.kind = Kind::points;
    for (const auto& pair : split(text.substr(7), ',')) {
      auto ve = split(pair, ':');
      if (ve.size() != 2) throw UsageError("--cor points:v1:e1,v2:e2,... (got '" + pair + "')");
      law.points.emplace_back(parse_double(ve[0], "--cor speed"), parse_double(ve[1], "--cor value"));
      check_cor_value(law.points.back().second, text);
    }
    std::sort(law.points.begin(), law.points.end());
    if (law.points.empty()) throw UsageError("--cor points: needs at least one point");
  } else {
    law.constant = parse_double(text, "--cor");
    check_cor_value(law.constant, text);
  }
  return law;
}

// ---------------------------------------------------------------------------------------------------
// Physics: RK4 free flight (exact for constant acceleration), impacts located by bisection.

namespace {
struct Flight {
  double g, drag_per_mass;  // a = -g z_hat - (k/m)|v| v
  cv::Vec4d derivative(const cv::Vec4d& s) const {
    double speed = std::hypot(s[2], s[3]);
    return {s[2], s[3], -drag_per_mass * speed * s[2], -g - drag_per_mass * speed * s[3]};
  }
  cv::Vec4d step(const cv::Vec4d& s, double h) const {
    cv::Vec4d k1 = derivative(s), k2 = derivative(s + 0.5 * h * k1), k3 = derivative(s + 0.5 * h * k2),
              k4 = derivative(s + h * k3);
    return s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
};
}  // namespace

DropTrajectory::DropTrajectory(const SynthPhysics& p, double until_s)
    : radius_(p.diameter_m / 2), gravity_(p.gravity_mps2) {
  if (!(p.diameter_m > 0 && p.density_kg_m3 > 0 && p.drop_height_m >= 0 && p.gravity_mps2 > 0))
    throw UsageError("synth: diameter, density and gravity must be > 0 and the drop height >= 0");
  const double mass = p.density_kg_m3 * M_PI / 6 * std::pow(p.diameter_m, 3);
  const double k_drag = p.air_drag ? 0.5 * 1.2 * 0.47 * M_PI * radius_ * radius_ : 0.0;
  const Flight flight{p.gravity_mps2, k_drag / mass};
  const double dt = p.air_drag ? 1e-5 : 1e-4;

  double t = 0;
  cv::Vec4d s(p.x_release_m, p.drop_height_m + radius_, p.vx_mps, 0.0);
  samples_.push_back({t, s});
  while (t < until_s) {
    cv::Vec4d next = flight.step(s, dt);
    if (next[1] >= radius_) {
      t += dt;
      s = next;
      samples_.push_back({t, s});
      continue;
    }
    double lo = 0, hi = dt;  // contact inside this step: find z = R
    for (int i = 0; i < 60; ++i) {
      double mid = 0.5 * (lo + hi);
      (flight.step(s, mid)[1] >= radius_ ? lo : hi) = mid;
    }
    t += hi;
    cv::Vec4d before = flight.step(s, hi);
    before[1] = radius_;
    samples_.push_back({t, before});
    double v_in = std::abs(before[3]);
    double e = p.cor(v_in);
    cv::Vec4d after(before[0], radius_, p.tangential_factor * before[2], e * v_in);
    bounces_.push_back({t, v_in, e * v_in, e, before[2], after[2]});
    if (e * v_in < p.min_rebound_mps) {
      rest_time_ = t;
      samples_.push_back({t, cv::Vec4d(before[0], radius_, 0, 0)});
      break;
    }
    s = after;
    samples_.push_back({t, s});
  }
}

cv::Vec4d DropTrajectory::state_at(double t) const {
  if (t <= samples_.front().t) return samples_.front().s;
  if (t >= samples_.back().t) {
    const auto& last = samples_.back();
    if (rest_time_ >= 0) return last.s;
    double h = t - last.t;  // beyond the integrated range: ballistic extrapolation
    return {last.s[0] + last.s[2] * h, last.s[1] + last.s[3] * h - 0.5 * gravity_ * h * h, last.s[2],
            last.s[3] - gravity_ * h};
  }
  auto it = std::upper_bound(samples_.begin(), samples_.end(), t, [](double v, const Sample& s) { return v < s.t; });
  const Sample& b = *it;
  const Sample& a = *(it - 1);
  // Cubic Hermite on position with the velocities as slopes: exact for constant acceleration.
  double h = b.t - a.t, u = (t - a.t) / h;
  double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u, h01 = -2 * u * u * u + 3 * u * u,
         h11 = u * u * u - u * u;
  double d00 = 6 * u * u - 6 * u, d10 = 3 * u * u - 4 * u + 1, d01 = -6 * u * u + 6 * u, d11 = 3 * u * u - 2 * u;
  cv::Vec4d out;
  for (int c = 0; c < 2; ++c) {
    out[c] = h00 * a.s[c] + h10 * h * a.s[c + 2] + h01 * b.s[c] + h11 * h * b.s[c + 2];
    out[c + 2] = (d00 * a.s[c] + d01 * b.s[c]) / h + d10 * a.s[c + 2] + d11 * b.s[c + 2];
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------
// Camera.

namespace {
struct Scene {
  const SynthCamera& cam;
  double radius_px;
  double plate_y;  // image row coordinate of the plate's surface
  cv::Mat background;  // light field without particle, float, 8-bit grey units

  double to_x_px(double x_m) const { return cam.width / 2.0 + x_m * 1000 / cam.mm_per_px; }
  double to_y_px(double z_m) const { return plate_y - z_m * 1000 / cam.mm_per_px; }
};

cv::Mat render_background(const SynthCamera& cam, int plate_top) {
  cv::Mat bg(cam.height, cam.width, CV_32F);
  const double level = cam.front_lit ? 40 : 210;
  const double cx = cam.width / 2.0, cy = cam.height / 2.0, r2max = cx * cx + cy * cy;
  cv::RNG texture(cam.seed * 7919u + 17u);
  std::vector<float> plate_texture(cam.width);
  for (auto& v : plate_texture) v = static_cast<float>(texture.uniform(-4.0, 4.0));
  for (int y = 0; y < cam.height; ++y) {
    float* row = bg.ptr<float>(y);
    for (int x = 0; x < cam.width; ++x) {
      double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
      double light = 1.0 - cam.vignetting * (dx * dx + dy * dy) / r2max;
      row[x] = static_cast<float>(y >= plate_top ? (cam.front_lit ? 110 : 50) * light + plate_texture[x]
                                                 : level * light);
    }
  }
  return bg;
}

// Adds the particle, averaged over the exposure, to `image` (float). Positions in pixels.
void draw_particle(cv::Mat& image, const Scene& scene, const std::vector<cv::Point2d>& centres) {
  const double r = scene.radius_px;
  double x0 = 1e30, x1 = -1e30, y0 = 1e30, y1 = -1e30;
  for (const auto& c : centres) {
    x0 = std::min(x0, c.x), x1 = std::max(x1, c.x), y0 = std::min(y0, c.y), y1 = std::max(y1, c.y);
  }
  int ix0 = std::max(0, static_cast<int>(std::floor(x0 - r - 2))), ix1 = std::min(image.cols, static_cast<int>(std::ceil(x1 + r + 2)));
  int iy0 = std::max(0, static_cast<int>(std::floor(y0 - r - 2))), iy1 = std::min(image.rows, static_cast<int>(std::ceil(y1 + r + 2)));
  const double inner = 0.35 * r;
  const double n = static_cast<double>(centres.size());
  for (int y = iy0; y < iy1; ++y) {
    float* row = image.ptr<float>(y);
    for (int x = ix0; x < ix1; ++x) {
      double covered = 0, light = 0;  // fraction of exposure covered, and particle light collected
      const double bg = row[x];
      for (const auto& c : centres) {
        double d = std::hypot(x + 0.5 - c.x, y + 0.5 - c.y);
        double cover = std::clamp(r + 0.5 - d, 0.0, 1.0);
        if (cover <= 0) continue;
        covered += cover;
        if (scene.cam.front_lit) {
          double shade = 0.55 + 0.45 * std::sqrt(std::max(0.0, 1.0 - (d * d) / (r * r)));
          light += cover * 215 * shade;
        } else if (scene.cam.transparent) {
          double centre = std::clamp(inner + 0.5 - d, 0.0, 1.0);
          light += (cover - centre) * 28 + centre * 0.92 * bg;
        } else {
          light += cover * 25;
        }
      }
      if (covered > 0) row[x] = static_cast<float>(bg * (1 - covered / n) + light / n);
    }
  }
}

std::string extension_for(const std::string& format) {
  if (format == "png" || format == "bmp" || format == "jpg") return "." + format;
  if (format == "tiff" || format == "tif") return ".tif";
  throw UsageError("--format must be png, bmp, jpg or tiff (got '" + format + "')");
}

// Noise from OpenCV's per-thread RNG, seeded per frame by the caller so that runs are reproducible.
cv::Mat finish_frame(const cv::Mat& light, double gain, const SynthCamera& cam) {
  const bool sixteen = cam.format == "tiff" || cam.format == "tif";
  cv::Mat noisy(light.size(), CV_32F);
  cv::randn(noisy, 0.0, cam.noise_sigma);
  noisy += light * gain;
  cv::Mat out;
  if (sixteen)
    noisy.convertTo(out, CV_16U, 257.0);
  else
    noisy.convertTo(out, CV_8U);
  return out;
}

double default_start_s(const SynthPhysics& p, const Scene& scene) {
  // Three blank frames before the sphere's bottom enters at the top edge (free fall, no drag).
  double view_top_m = scene.plate_y * scene.cam.mm_per_px / 1000.0;
  double fall = p.drop_height_m - view_top_m;
  if (fall <= 0) return 0.0;  // released inside the view: no blank frame
  return std::max(0.0, std::sqrt(2 * fall / p.gravity_mps2) - 3.0 / scene.cam.fps);
}
}  // namespace

nlohmann::json SynthTruth::to_json(const SynthPhysics& p, const SynthCamera& c) const {
  nlohmann::json j;
  j["generator"] = "cor synth " COR_VERSION;
  j["coordinates"] = "pixels: x right, y down, origin at the top-left pixel's top-left corner; t from frame 0";
  j["physics"] = {{"diameter_m", p.diameter_m},         {"density_kg_m3", p.density_kg_m3},
                  {"drop_height_m", p.drop_height_m},   {"vx_mps", p.vx_mps},
                  {"tangential_factor", p.tangential_factor}, {"cor", p.cor.describe()},
                  {"gravity_mps2", p.gravity_mps2},     {"air_drag", p.air_drag}};
  j["camera"] = {{"fps", c.fps},           {"width", c.width},         {"height", c.height},
                 {"mm_per_px", c.mm_per_px}, {"exposure_s", c.exposure_s}, {"front_lit", c.front_lit},
                 {"transparent", c.transparent}, {"vignetting", c.vignetting}, {"flicker", c.flicker},
                 {"noise_sigma", c.noise_sigma}, {"plate_rows", c.plate_rows}, {"format", c.format},
                 {"seed", c.seed}};
  j["plate_y_px"] = plate_y_px;
  j["release_t_s"] = release_t_s;
  j["diameter_px"] = p.diameter_m * 1000 / c.mm_per_px;
  auto& jb = j["bounces"] = nlohmann::json::array();
  for (size_t i = 0; i < bounces.size(); ++i) {
    const auto& b = bounces[i];
    jb.push_back({{"bounce", i + 1}, {"t_impact_s", b.t_s}, {"v_impact_mps", b.v_impact_mps},
                  {"v_rebound_mps", b.v_rebound_mps}, {"cor", b.cor}, {"vx_impact_mps", b.vx_impact_mps},
                  {"vx_rebound_mps", b.vx_rebound_mps}});
  }
  auto& jf = j["frames"] = nlohmann::json::array();
  for (const auto& f : frames)
    jf.push_back({{"frame", f.frame}, {"t_s", f.t_s}, {"x_px", f.x_px}, {"y_px", f.y_px}, {"in_view", f.in_view}});
  return j;
}

SynthTruth render_drop_test(const SynthPhysics& physics, const SynthCamera& cam, const std::filesystem::path& folder,
                            const std::function<void(size_t, size_t)>& progress) {
  if (!(cam.fps > 0)) throw UsageError("--fps must be > 0");
  if (cam.width < 16 || cam.height < 16) throw UsageError("--width and --height must be at least 16");
  if (!(cam.mm_per_px > 0)) throw UsageError("--mm-per-px must be > 0");
  if (!(cam.exposure_s >= 0 && cam.exposure_s <= 1.0 / cam.fps))
    throw UsageError("--exposure-s must be in [0, 1/fps]");
  if (cam.plate_rows < 0 || cam.plate_rows >= cam.height) throw UsageError("--plate-rows out of the image");
  const std::string ext = extension_for(cam.format);

  const int plate_top = cam.height - cam.plate_rows;
  Scene scene{cam, physics.diameter_m * 500 / cam.mm_per_px, static_cast<double>(plate_top),
              render_background(cam, plate_top)};
  const double start = cam.start_s >= 0 ? cam.start_s : default_start_s(physics, scene);
  const double max_duration = 4000 / cam.fps + start;
  DropTrajectory trajectory(physics, std::min(max_duration, 5.0));
  int frames = cam.frames;
  if (frames <= 0) {
    double end = trajectory.rest_time() >= 0 ? trajectory.rest_time() + 10 / cam.fps : max_duration;
    frames = std::clamp(static_cast<int>(std::ceil((end - start) * cam.fps)), 1, 4000);
  }

  SynthTruth truth;
  truth.plate_y_px = plate_top;
  truth.release_t_s = -start;
  for (const auto& b : trajectory.bounces()) {
    if (b.t_s - start > (frames - 1) / cam.fps) break;
    if (b.t_s < start) continue;
    TruthBounce shifted = b;
    shifted.t_s -= start;
    truth.bounces.push_back(shifted);
  }
  for (int k = 0; k < frames; ++k) {
    cv::Vec4d s = trajectory.state_at(start + k / cam.fps);
    double x = scene.to_x_px(s[0]), y = scene.to_y_px(s[1]), r = scene.radius_px;
    bool in_view = x - r >= 0 && x + r <= cam.width && y - r >= 0 && y + r <= cam.height;
    truth.frames.push_back({k, k / cam.fps, x, y, in_view});
  }

  ensure_directory(folder);
  std::atomic<int> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::string failure;
  std::mutex report_mutex;
  auto worker = [&] {
    for (int k = next++; k < frames && !failed; k = next++) {
      double t = start + k / cam.fps;
      const cv::Vec4d now = trajectory.state_at(t);
      double speed = std::hypot(now[2], now[3]) * 1000 / cam.mm_per_px;
      int samples = std::clamp(static_cast<int>(std::ceil(speed * cam.exposure_s / 0.25)) + 1, 1, 256);
      std::vector<cv::Point2d> centres;
      for (int j = 0; j < samples; ++j) {
        double tj = t + cam.exposure_s * ((j + 0.5) / samples - 0.5);
        cv::Vec4d s = trajectory.state_at(tj);
        centres.emplace_back(scene.to_x_px(s[0]), scene.to_y_px(s[1]));
      }
      cv::Mat light = scene.background.clone();
      draw_particle(light, scene, centres);
      cv::RNG rng(cam.seed * 1000003u + static_cast<unsigned>(k));
      double gain = 1.0 + (cam.flicker > 0 ? rng.uniform(-cam.flicker, cam.flicker) : 0.0);
      cv::theRNG() = cv::RNG(cam.seed * 2654435761u + static_cast<unsigned>(k) * 97u + 1u);
      cv::Mat frame = finish_frame(light, gain, cam);
      char name[32];
      std::snprintf(name, sizeof name, "frame_%05d", k);
      try {
        write_atomic_with(folder / (std::string(name) + ext), [&](const std::filesystem::path& tmp) {
          if (!image_io::write(tmp, frame)) throw Error("image encoder failed");
        });
      } catch (const std::exception& e) {
        std::lock_guard lock(report_mutex);
        failed = true;
        failure = e.what();
      }
      int d = ++done;
      std::lock_guard lock(report_mutex);
      if (progress) progress(static_cast<size_t>(d), static_cast<size_t>(frames));
    }
  };
  std::vector<std::thread> pool;
  unsigned threads = std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
  for (unsigned i = 0; i < threads; ++i) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
  if (failed) throw Error(failure);
  write_file_atomic(folder / "truth.json", truth.to_json(physics, cam).dump(1));
  return truth;
}

}  // namespace cor::tracker

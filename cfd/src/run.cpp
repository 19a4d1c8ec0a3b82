#include "cor/cfd/run.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/plot.hpp"
#include "cor/common/progress.hpp"
#include "cor/common/strings.hpp"
#include "cor/cfd/snapshot.hpp"
#include "cor/dem/restitution_check.hpp"

namespace cor::cfd {

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Mean and standard deviation of a stream (Welford: no cancellation over long windows).
struct Stats {
  long n = 0;
  double mean = 0, m2 = 0;
  void add(double x) {
    ++n;
    const double d = x - mean;
    mean += d / static_cast<double>(n);
    m2 += d * (x - mean);
  }
  double std_dev() const { return n > 1 ? std::sqrt(m2 / static_cast<double>(n - 1)) : 0.0; }
};

// Time-averaged quantities over the averaging window.
struct Window {
  Stats dp, height, top, ke_t, ke_r;
};

// Every series row's pressure drop, for the plot (the whole run: the start-up shows how the bed lifts).
struct PressureTrace {
  std::vector<double> t, dp;
};

class Recorder {
 public:
  Recorder(const CoupledSimulation& cpl, const CfdCase& c)
      : cpl_(cpl), c_(c), h0_(cpl.sample().bed_height_m), weight_(cpl.bed_weight_per_area_Pa()),
        series_({"time_s", "particles", "bed_height_m", "top_height_m", "expansion_ratio", "pressure_drop_Pa",
                 "dp_over_weight", "ke_translational_J", "ke_rotational_J", "mean_vz_mps", "dem_steps_per_gas_step",
                 "pressure_iterations", "momentum_sweeps", "continuity_residual", "lost_particles"}),
        profile_(c.profiles, c.grid.lo.x, c.grid.hi.x, 0.5 * (c.grid.lo.y + c.grid.hi.y), c.grid.lo.z),
        gas_profile_(c.profiles, cpl.gas().grid()) {}

  // `continuity`: the gas step's worst cell mass imbalance over the inflow (0 before the first step).
  void record(long gas_step, long lost, double continuity = 0) {
    const bool in_window = cpl_.time() >= c_.average_from_s;
    if (gas_step % c_.series_every != 0 && !in_window) return;
    const BedSample s = cpl_.sample();
    if (in_window) add_to_window(s);
    if (gas_step % c_.series_every != 0) return;
    trace_.t.push_back(s.time_s);
    trace_.dp.push_back(s.pressure_drop_Pa);
    series_.add_row({format_double(s.time_s), std::to_string(s.particles), format_double(s.bed_height_m),
                     format_double(s.top_height_m), format_double(s.bed_height_m / h0_),
                     format_double(s.pressure_drop_Pa), format_double(s.pressure_drop_Pa / weight_),
                     format_double(s.ke_translational_J), format_double(s.ke_rotational_J),
                     format_double(s.mean_vz_mps), std::to_string(cpl_.dem_steps_for_next_gas_step()),
                     std::to_string(s.pressure_iterations), std::to_string(s.momentum_sweeps), format_double(continuity),
                     std::to_string(lost)});
  }

  void save(const std::filesystem::path& dir) const {
    series_.save(dir / "series.csv");
    save_profiles(dir);
    plot_pressure(dir);
    plot_profiles(dir);
  }

  // Window statistics are null (NaN) when the window saw no sample (a run failing before it opened): a 0
  // would read as a measurement.
  json summary() const {
    const double none = std::nan("");
    if (w_.dp.n == 0)
      return {{"bed_expansion_ratio", none}, {"settled_bed_height_m", h0_}, {"dp_mean_Pa", none}, {"dp_std_Pa", none},
              {"bed_weight_per_area_Pa", weight_}, {"ke_translational_J", none}, {"ke_rotational_J", none},
              {"window_samples", 0}, {"settled_solid_fraction", solid_fraction0_}};
    return {{"bed_expansion_ratio", w_.height.mean / h0_},
            {"settled_bed_height_m", h0_},
            {"bed_height_m", w_.height.mean},
            {"top_height_95_m", w_.top.mean},
            {"dp_mean_Pa", w_.dp.mean},
            {"dp_std_Pa", w_.dp.std_dev()},
            {"bed_weight_per_area_Pa", weight_},
            {"dp_over_weight", w_.dp.mean / weight_},
            {"ke_translational_J", w_.ke_t.mean},
            {"ke_rotational_J", w_.ke_r.mean},
            {"window_samples", w_.dp.n},
            {"settled_solid_fraction", solid_fraction0_},
            {"profiles", profile_summary()}};
  }
  void set_settled_solid_fraction(double f) { solid_fraction0_ = f; }

 private:
  void add_to_window(const BedSample& s) {
    w_.dp.add(s.pressure_drop_Pa);
    w_.height.add(s.bed_height_m);
    w_.top.add(s.top_height_m);
    w_.ke_t.add(s.ke_translational_J);
    w_.ke_r.add(s.ke_rotational_J);
    profile_.accumulate(cpl_.dem());
    gas_profile_.accumulate(cpl_.gas());
  }

  // Particle-weighted mean vz of bins `a` and `b` (one bin when equal) at height h; NaN when none came.
  double pooled_vz(size_t h, int a, int b) const {
    double sum = 0;
    long n = 0;
    for (int bin : {a, b}) {
      const long k = profile_.count(h, bin);
      if (k > 0) sum += profile_.mean_vz(h, bin) * static_cast<double>(k), n += k;
      if (a == b) break;
    }
    return n > 0 ? sum / static_cast<double>(n) : std::nan("");
  }

  // The spout and the annulus in one number each per height: the central bin (two for an even count) and
  // the two bins at the walls, pooled over their particles.
  json profile_summary() const {
    const int bins = c_.profiles.bins;
    json centre = json::array(), wall = json::array();
    for (size_t h = 0; h < c_.profiles.heights_m.size(); ++h) {
      centre.push_back(pooled_vz(h, (bins - 1) / 2, bins / 2));
      wall.push_back(pooled_vz(h, 0, bins - 1));
    }
    return {{"heights_m", c_.profiles.heights_m}, {"centre_vy_mps", centre}, {"wall_vy_mps", wall}};
  }

  void save_profiles(const std::filesystem::path& dir) const {
    CsvWriter csv({"height_m", "x_m", "vy_mps", "samples", "void_fraction", "gas_vy_mps"},
                  {"time-averaged vertical particle velocity (vy: the thesis's vertical axis; z here), central slab",
                   "samples: particle samples in the bin; void_fraction, gas_vy_mps: gas volume fraction and "
                   "interstitial vertical gas velocity, volume mean over the same region"});
    for (size_t h = 0; h < c_.profiles.heights_m.size(); ++h)
      for (int b = 0; b < c_.profiles.bins; ++b)
        csv.add_row({format_double(c_.profiles.heights_m[h]), format_double(profile_.bin_centre(b)),
                     format_double(profile_.mean_vz(h, b)), std::to_string(profile_.count(h, b)),
                     format_double(gas_profile_.mean_void_fraction(h, b)), format_double(gas_profile_.mean_vz(h, b))});
    csv.save(dir / "profiles.csv");
  }

  void plot_pressure(const std::filesystem::path& dir) const {
    if (trace_.t.size() < 2) return;
    Plot plot("Pressure drop (horizontal: buoyant bed weight; vertical: averaging starts)",
              "time since gas start (s)", "pressure drop (Pa)");
    plot.line(trace_.t, trace_.dp, palette(0), "dp").horizontal_line(weight_, palette(1));
    plot.vertical_line(c_.average_from_s, palette(7));
    plot.save_png(dir / "pressure_drop.png");
  }

  void plot_profiles(const std::filesystem::path& dir) const {
    if (profile_.samples() == 0) return;
    Plot plot("Time-averaged vertical particle velocity", "x (m)", "v_z (m/s)");
    add_profile_lines(plot, [&](size_t h, int b) { return profile_.mean_vz(h, b); });
    plot.horizontal_line(0, palette(7));
    plot.save_png(dir / "profiles.png");
    Plot eps("Time-averaged gas void fraction", "x (m)", "void fraction");
    add_profile_lines(eps, [&](size_t h, int b) { return gas_profile_.mean_void_fraction(h, b); });
    eps.save_png(dir / "gas_void_fraction_profiles.png");
    Plot gas("Time-averaged interstitial vertical gas velocity", "x (m)", "u_z (m/s)");
    add_profile_lines(gas, [&](size_t h, int b) { return gas_profile_.mean_vz(h, b); });
    gas.horizontal_line(0, palette(7));
    gas.save_png(dir / "gas_velocity_profiles.png");
  }

  // One line per profile height, skipping bins without a value.
  template <class Value>
  void add_profile_lines(Plot& plot, Value value) const {
    for (size_t h = 0; h < c_.profiles.heights_m.size(); ++h) {
      std::vector<double> x, v;
      for (int b = 0; b < c_.profiles.bins; ++b)
        if (std::isfinite(value(h, b))) x.push_back(profile_.bin_centre(b)), v.push_back(value(h, b));
      plot.line(x, v, palette(h), "z = " + format_sig(c_.profiles.heights_m[h], 3) + " m");
    }
  }

  const CoupledSimulation& cpl_;
  const CfdCase& c_;
  double h0_, weight_, solid_fraction0_ = 0;
  CsvWriter series_;
  VelocityProfile profile_;
  GasProfile gas_profile_;
  Window w_;
  PressureTrace trace_;
};

void settle(dem::Simulation& sim, const CfdCase& c, bool progress, long max_steps) {
  const double wanted = c.dem.steps > 0 ? static_cast<double>(c.dem.steps) : std::ceil(*c.dem.duration_s / sim.dt());
  dem::check_step_count(wanted > 9e18 ? std::numeric_limits<long>::max() : static_cast<long>(wanted), max_steps, sim.dt(),
                        "case " + c.name + " (settling)");
  const long steps = static_cast<long>(wanted);
  Progress bar("settling", static_cast<size_t>(steps), progress, "steps");
  for (long n = 0; n < steps; n += 1000) {
    sim.run(std::min(1000L, steps - n));
    bar.update(static_cast<size_t>(std::min(steps, n + 1000)));
  }
  bar.finish();
}

// The settled bed, in the DEM's positions-file format (insert "file"): a case can start from it and skip
// the settling.
void save_settled(const dem::Simulation& sim, const std::filesystem::path& path) {
  CsvWriter csv({"x_m", "y_m", "z_m", "radius_m"});
  for (size_t i = 0; i < sim.size(); ++i) {
    const dem::Vec3& x = sim.positions()[i];
    csv.add_row({format_double(x.x), format_double(x.y), format_double(x.z), format_double(sim.radii()[i])});
  }
  csv.save(path);
}

void check_lost(const dem::Simulation& sim, size_t start, const CfdCase& c) {
  const double lost = static_cast<double>(start - sim.size());
  if (lost > c.max_lost_fraction * static_cast<double>(start))
    throw Error("particles lost through the outlet: " + format_double(lost) + " of " + std::to_string(start) +
                " (more than max_lost_fraction " + format_double(c.max_lost_fraction) + ")");
}

json describe(const CfdCase& c, const dem::Simulation& sim, const GasSolver& gas) {
  return {{"case", c.name},
          {"restitution", sim.restitution().description()},
          {"drag", c.drag},
          {"pressure_tolerance", c.solver.pressure_tolerance},
          {"convection", c.solver.convection == Convection::implicit_upwind ? "implicit" : "explicit"},
          {"max_courant", c.solver.max_courant},
          {"particles", sim.size()},
          {"cells", {c.grid.cells[0], c.grid.cells[1], c.grid.cells[2]}},
          {"dem_dt_s", sim.dt()},
          {"gas_density_kg_m3", gas.density()},
          {"duration_s", c.duration_s},
          {"average_from_s", c.average_from_s}};
}

// Snapshots of an earlier run in the same folder would sit beside the new index unlisted.
void remove_old_snapshots(const std::filesystem::path& dir) {
  std::filesystem::remove(dir / "snapshots.xdmf");
  if (!std::filesystem::is_directory(dir / "snapshots")) return;
  for (const auto& entry : std::filesystem::directory_iterator(dir / "snapshots")) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("snapshot_", 0) == 0 && entry.path().extension() == ".h5") std::filesystem::remove(entry.path());
  }
}

// Overlap of [a0, a1] and [b0, b1] (0 when apart).
double overlap(double a0, double a1, double b0, double b1) { return std::max(0.0, std::min(a1, b1) - std::max(a0, b0)); }

}  // namespace

GasProfile::GasProfile(const ProfileSpec& spec, const Grid& grid) : bins_(spec.bins) {
  // The same checks and regions as the particles' profile.
  const double x_lo = grid.lo(0), x_hi = grid.hi(0), y_centre = 0.5 * (grid.lo(1) + grid.hi(1));
  (void)VelocityProfile(spec, x_lo, x_hi, y_centre, grid.lo(2));
  const double bin_width = (x_hi - x_lo) / bins_;
  for (double height : spec.heights_m)
    for (int b = 0; b < bins_; ++b)
      regions_.push_back(shares_of(grid,
                                   {x_lo + b * bin_width, y_centre - spec.depth_half_width_m,
                                    grid.lo(2) + height - spec.slab_half_height_m},
                                   {x_lo + (b + 1) * bin_width, y_centre + spec.depth_half_width_m,
                                    grid.lo(2) + height + spec.slab_half_height_m}));
  eps_sum_.assign(regions_.size(), 0.0);
  vz_sum_.assign(regions_.size(), 0.0);
}

std::vector<GasProfile::Share> GasProfile::shares_of(const Grid& grid, const std::array<double, 3>& lo,
                                                     const std::array<double, 3>& hi) {
  std::vector<Share> shares;
  double total = 0;
  for (int k = 0; k < grid.n(2); ++k)
    for (int j = 0; j < grid.n(1); ++j)
      for (int i = 0; i < grid.n(0); ++i) {
        const Index3 c{i, j, k};
        double w = 1;
        for (int a = 0; a < 3; ++a)
          w *= overlap(lo[a], hi[a], grid.lo(a) + c[a] * grid.h(a), grid.lo(a) + (c[a] + 1) * grid.h(a));
        if (w > 0) shares.push_back({c, w}), total += w;
      }
  for (Share& s : shares) s.weight /= total;
  return shares;
}

void GasProfile::accumulate(const GasSolver& gas) {
  for (size_t r = 0; r < regions_.size(); ++r)
    for (const Share& s : regions_[r]) {
      eps_sum_[r] += s.weight * gas.void_fraction()[gas.grid().cell(s.cell)];
      vz_sum_[r] += s.weight * gas.cell_velocity(s.cell).z;
    }
  ++samples_;
}

double GasProfile::mean(const std::vector<double>& sums, size_t height, int bin) const {
  const size_t r = height * static_cast<size_t>(bins_) + static_cast<size_t>(bin);
  if (samples_ == 0 || regions_.at(r).empty()) return std::nan("");
  return sums[r] / static_cast<double>(samples_);
}

double GasProfile::mean_void_fraction(size_t height, int bin) const { return mean(eps_sum_, height, bin); }
double GasProfile::mean_vz(size_t height, int bin) const { return mean(vz_sum_, height, bin); }

json run_cfd_case(const CfdCase& c, const CfdRunOptions& options) {
  ensure_directory(options.out_dir);
  const auto start = Clock::now();
  dem::Simulation sim(c.dem.setup);
  settle(sim, c, options.progress, options.max_steps);
  const double settle_wall = seconds_since(start);
  save_settled(sim, options.out_dir / "settled.csv");
  const auto drag = make_drag_model(c.drag);
  GasSolver gas(Grid(c.grid), c.gas, c.boundaries, c.solver);
  CoupledSimulation cpl(sim, gas, *drag, c.coupled);
  Recorder rec(cpl, c);
  rec.set_settled_solid_fraction(cpl.bed_solid_fraction());
  json summary = describe(c, sim, gas);
  const size_t start_count = sim.size();
  const auto coupled_start = Clock::now();
  long gas_steps = 0;
  remove_old_snapshots(options.out_dir);
  SnapshotSeries snapshots(options.out_dir, c.snapshot_every_s);
  try {
    Progress bar("coupled", static_cast<size_t>(std::ceil(c.duration_s * 1000)), options.progress, "ms");
    rec.record(0, 0);
    snapshots.take_if_due(cpl);
    while (cpl.time() < c.duration_s) {
      const StepReport report = cpl.step();
      ++gas_steps;
      rec.record(gas_steps, static_cast<long>(start_count - sim.size()),
                 report.inflow_m3_s > 0 ? report.max_continuity_residual_m3_s / report.inflow_m3_s : 0.0);
      check_lost(sim, start_count, c);
      snapshots.take_if_due(cpl);
      bar.update(static_cast<size_t>(cpl.time() * 1000));
    }
    // A failed step is not snapshotted: the DEM may be a gas step ahead of the gas it left unchanged.
    snapshots.take_last(cpl);
    bar.finish();
    summary["status"] = "ok";
  } catch (const std::exception& e) {
    summary["status"] = "failed";
    summary["error"] = e.what();
  }
  summary.update(rec.summary());
  summary["gas_steps"] = gas_steps;
  summary["lost_particles"] = start_count - sim.size();
  summary["snapshots"] = snapshots.records().size();
  summary["wall_time_settling_s"] = settle_wall;
  summary["wall_time_coupled_s"] = seconds_since(coupled_start);
  summary["wall_s_per_simulated_s"] = cpl.time() > 0 ? seconds_since(coupled_start) / cpl.time() : 0.0;
  summary["wall_time_s"] = seconds_since(start);
  const CoupledWallTimes& parts = cpl.wall_times();
  summary["wall_time_parts_s"] = {{"forces", parts.forces_s},       {"dem", parts.dem_s},
                                  {"deposit", parts.deposit_s},     {"gas", parts.gas_s},
                                  {"gas_predictor", parts.predictor_s}, {"gas_pressure", parts.pressure_s}};
  summary["restitution_usage"] = dem::usage_json(sim.restitution().usage());
  rec.save(options.out_dir);
  write_file_atomic(options.out_dir / "summary.json", summary.dump(2) + "\n");
  if (summary["status"] != "ok") throw Error(summary["error"].get<std::string>());
  return summary;
}

bool is_cfd_case_file(const std::filesystem::path& case_file) {
  try {
    const json j = json::parse(read_text_file(case_file));
    return j.is_object() && j.contains("gas");
  } catch (const std::exception&) {
    return false;
  }
}

json run_cfd_case_file(const CaseFileRun& run) {
  CfdCase c = load_cfd_case(run.case_file, run.restitution, run.overrides);
  if (run.threads > 0) c.dem.setup.threads = run.threads, c.dem.setup_threads_auto = false;
  CfdRunOptions options;
  options.out_dir = run.out_dir.empty() ? std::filesystem::path("out/cfd") / c.name : run.out_dir;
  options.progress = !run.quiet;
  options.max_steps = run.max_steps;
  json s;
  try {
    s = run_cfd_case(c, options);
  } catch (const std::exception&) {
    // The failed run's summary is in the output folder; the copy says the same.
    if (!run.summary.empty() && std::filesystem::exists(options.out_dir / "summary.json"))
      write_file_atomic(run.summary, read_text_file(options.out_dir / "summary.json"));
    throw;
  }
  if (!run.summary.empty()) write_file_atomic(run.summary, s.dump(2) + "\n");
  if (run.quiet) return s;
  std::printf("%s (%s): %zu particles, bed expansion %.3f, dp %.1f +- %.1f Pa (bed weight %.1f Pa/m^2), "
              "KE per particle %.3g J translational, %.3g J rotational; %.0f s wall per simulated s\noutputs in %s\n",
              c.name.c_str(), s["restitution"].get<std::string>().c_str(), s["particles"].get<size_t>(),
              s["bed_expansion_ratio"].get<double>(), s["dp_mean_Pa"].get<double>(), s["dp_std_Pa"].get<double>(),
              s["bed_weight_per_area_Pa"].get<double>(), s["ke_translational_J"].get<double>(),
              s["ke_rotational_J"].get<double>(), s["wall_s_per_simulated_s"].get<double>(), options.out_dir.c_str());
  std::printf("%s\n", dem::usage_line(s.value("restitution_usage", json::object())).c_str());
  return s;
}

}  // namespace cor::cfd

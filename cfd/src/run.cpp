#include "cor/cfd/run.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/plot.hpp"
#include "cor/common/progress.hpp"
#include "cor/common/strings.hpp"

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
                 "pressure_iterations", "continuity_residual", "lost_particles"}),
        profile_(c.profiles, c.grid.lo.x, c.grid.hi.x, 0.5 * (c.grid.lo.y + c.grid.hi.y), c.grid.lo.z) {}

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
                     std::to_string(s.pressure_iterations), format_double(continuity), std::to_string(lost)});
  }

  void save(const std::filesystem::path& dir) const {
    series_.save(dir / "series.csv");
    save_profiles(dir);
    plot_pressure(dir);
    plot_profiles(dir);
  }

  json summary() const {
    return {{"bed_expansion_ratio", w_.height.mean / h0_},
            {"settled_bed_height_m", h0_},
            {"bed_height_m", w_.height.mean},
            {"top_height_95_m", w_.top.mean},
            {"dp_mean_Pa", w_.dp.mean},
            {"dp_std_Pa", w_.dp.std_dev()},
            {"bed_weight_per_area_Pa", weight_},
            {"ke_translational_J", w_.ke_t.mean},
            {"ke_rotational_J", w_.ke_r.mean},
            {"window_samples", w_.dp.n},
            {"settled_solid_fraction", solid_fraction0_}};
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
  }

  void save_profiles(const std::filesystem::path& dir) const {
    CsvWriter csv({"height_m", "x_m", "vy_mps", "samples"},
                  {"time-averaged vertical particle velocity (vy: the thesis's vertical axis; z here), central slab"});
    for (size_t h = 0; h < c_.profiles.heights_m.size(); ++h)
      for (int b = 0; b < c_.profiles.bins; ++b)
        csv.add_row({format_double(c_.profiles.heights_m[h]), format_double(profile_.bin_centre(b)),
                     format_double(profile_.mean_vz(h, b)), std::to_string(profile_.count(h, b))});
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
    for (size_t h = 0; h < c_.profiles.heights_m.size(); ++h) {
      std::vector<double> x, v;
      for (int b = 0; b < c_.profiles.bins; ++b)
        if (profile_.count(h, b) > 0) x.push_back(profile_.bin_centre(b)), v.push_back(profile_.mean_vz(h, b));
      plot.line(x, v, palette(h), "z = " + format_sig(c_.profiles.heights_m[h], 3) + " m");
    }
    plot.horizontal_line(0, palette(7));
    plot.save_png(dir / "profiles.png");
  }

  const CoupledSimulation& cpl_;
  const CfdCase& c_;
  double h0_, weight_, solid_fraction0_ = 0;
  CsvWriter series_;
  VelocityProfile profile_;
  Window w_;
  PressureTrace trace_;
};

void settle(dem::Simulation& sim, const CfdCase& c, bool progress) {
  const long steps = c.dem.steps > 0 ? c.dem.steps : static_cast<long>(std::ceil(*c.dem.duration_s / sim.dt()));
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
          {"particles", sim.size()},
          {"cells", {c.grid.cells[0], c.grid.cells[1], c.grid.cells[2]}},
          {"dem_dt_s", sim.dt()},
          {"gas_density_kg_m3", gas.density()},
          {"duration_s", c.duration_s},
          {"average_from_s", c.average_from_s}};
}

}  // namespace

json run_cfd_case(const CfdCase& c, const CfdRunOptions& options) {
  ensure_directory(options.out_dir);
  const auto start = Clock::now();
  dem::Simulation sim(c.dem.setup);
  settle(sim, c, options.progress);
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
  try {
    Progress bar("coupled", static_cast<size_t>(std::ceil(c.duration_s * 1000)), options.progress, "ms");
    rec.record(0, 0);
    while (cpl.time() < c.duration_s) {
      const StepReport report = cpl.step();
      ++gas_steps;
      rec.record(gas_steps, static_cast<long>(start_count - sim.size()),
                 report.inflow_m3_s > 0 ? report.max_continuity_residual_m3_s / report.inflow_m3_s : 0.0);
      check_lost(sim, start_count, c);
      bar.update(static_cast<size_t>(cpl.time() * 1000));
    }
    bar.finish();
    summary["status"] = "ok";
  } catch (const std::exception& e) {
    summary["status"] = "failed";
    summary["error"] = e.what();
  }
  summary.update(rec.summary());
  summary["gas_steps"] = gas_steps;
  summary["lost_particles"] = start_count - sim.size();
  summary["wall_time_settling_s"] = settle_wall;
  summary["wall_time_coupled_s"] = seconds_since(coupled_start);
  summary["wall_s_per_simulated_s"] = cpl.time() > 0 ? seconds_since(coupled_start) / cpl.time() : 0.0;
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
  CfdCase c = load_cfd_case(run.case_file, run.restitution);
  if (run.threads > 0) c.dem.setup.threads = run.threads, c.dem.setup_threads_auto = false;
  CfdRunOptions options;
  options.out_dir = run.out_dir.empty() ? std::filesystem::path("out/cfd") / c.name : run.out_dir;
  options.progress = !run.quiet;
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
  return s;
}

}  // namespace cor::cfd

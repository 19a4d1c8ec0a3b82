#include "cor/cfd/run.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <sstream>
#include <thread>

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

// --- cor cfd compare ------------------------------------------------------------------------------------

namespace cor::cfd {

namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

// One run of the comparison and what became of it.
struct ComparedRun {
  std::string restitution, name;
  fs::path dir;
  bool reused = false;
  pid_t pid = -1;
  json summary;       // null when the run left none
  std::string error;  // empty when it succeeded
};

// What a run's result depends on; recorded in its folder so that a changed case is run again.
json run_inputs(const fs::path& case_file, const std::string& restitution) {
  return {{"case", json::parse(read_text_file(case_file))}, {"restitution", restitution}};
}

std::optional<json> read_json(const fs::path& path) {
  try {
    return json::parse(read_text_file(path));
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

bool reusable(const ComparedRun& run, const json& inputs) {
  const auto summary = read_json(run.dir / "summary.json");
  return summary && summary->value("status", "") == "ok" && read_json(run.dir / "compare_input.json") == inputs;
}

// A fresh run's folder: no summary of an earlier run (so that a crash cannot look finished), its inputs
// recorded for the reuse check.
void prepare_folder(const RestitutionComparison& cmp, const ComparedRun& run) {
  ensure_directory(run.dir);
  fs::remove(run.dir / "summary.json");
  write_file_atomic(run.dir / "compare_input.json", run_inputs(cmp.case_file, run.restitution).dump(2) + "\n");
}

// `cor cfd run` for one restitution, stdout (and stderr, unless it shows its progress on the terminal)
// into the run's log.txt.
pid_t start_run(const RestitutionComparison& cmp, const ComparedRun& run, bool show_progress) {
  std::vector<std::string> args{cmp.program.string(), "cfd", "run", cmp.case_file.string(), "--restitution",
                                run.restitution, "--out", run.dir.string()};
  if (cmp.threads > 0) args.insert(args.end(), {"--threads", std::to_string(cmp.threads)});
  if (!show_progress) args.push_back("--quiet");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  const std::string log = (run.dir / "log.txt").string();
  posix_spawn_file_actions_addopen(&files, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (!show_progress) posix_spawn_file_actions_adddup2(&files, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  const int status = posix_spawn(&pid, argv[0], &files, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  if (status != 0) throw Error("cannot start " + cmp.program.string() + ": " + std::strerror(status));
  return pid;
}

// The run's summary, and its error when it did not succeed (from the summary, else from the exit status).
void collect(ComparedRun& run, int wait_status) {
  const auto summary = read_json(run.dir / "summary.json");
  run.summary = summary.value_or(json());
  if (summary && summary->value("status", "") == "ok" && WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0) return;
  if (summary && summary->contains("error")) run.error = (*summary)["error"].get<std::string>();
  else if (WIFSIGNALED(wait_status)) run.error = "killed by signal " + std::to_string(WTERMSIG(wait_status));
  else run.error = "exit status " + std::to_string(WEXITSTATUS(wait_status));
  run.error += " (see " + (run.dir / "log.txt").string() + ")";
}

double number_or_nan(const json& j) { return j.is_number() ? j.get<double>() : std::nan(""); }

std::string field(const json& summary, const std::string& key) {
  return summary.is_object() && summary.contains(key) && summary[key].is_number() ? format_double(summary[key].get<double>())
                                                                                  : "";
}

std::vector<double> profile_heights(const std::vector<ComparedRun>& runs) {
  for (const ComparedRun& r : runs)
    if (r.summary.is_object() && r.summary.contains("profiles"))
      return r.summary["profiles"]["heights_m"].get<std::vector<double>>();
  return {};
}

constexpr const char* kScalarColumns[] = {"bed_expansion_ratio", "dp_mean_Pa",         "dp_std_Pa",
                                          "bed_weight_per_area_Pa", "dp_over_weight", "ke_translational_J",
                                          "ke_rotational_J"};

// The table: one row per run, its numbers the run's summary.json values (profiles: centre and wall vy per
// height).
ordered_json comparison_rows(const std::vector<ComparedRun>& runs, const std::vector<double>& heights) {
  ordered_json rows = ordered_json::array();
  for (const ComparedRun& r : runs) {
    ordered_json row = {{"run", r.name}, {"restitution", r.restitution}, {"status", r.error.empty() ? "ok" : "failed"},
                {"reused", r.reused}};
    for (const char* key : kScalarColumns) row[key] = field(r.summary, key);
    for (size_t h = 0; h < heights.size(); ++h) {
      const json p = r.summary.is_object() ? r.summary.value("profiles", json::object()) : json::object();
      const auto at = [&](const char* key) {
        return p.contains(key) && h < p[key].size() && p[key][h].is_number() ? format_double(p[key][h].get<double>())
                                                                             : std::string();
      };
      row["vy_centre_mps_z" + format_double(heights[h])] = at("centre_vy_mps");
      row["vy_wall_mps_z" + format_double(heights[h])] = at("wall_vy_mps");
    }
    row["wall_time_s"] = field(r.summary, "wall_time_s");
    row["error"] = r.error;
    rows.push_back(row);
  }
  return rows;
}

std::string as_text(const ordered_json& value) {
  return value.is_string() ? value.get<std::string>() : value.is_boolean() ? (value.get<bool>() ? "yes" : "no") : value.dump();
}

void save_comparison_csv(const fs::path& path, const ordered_json& rows) {
  std::vector<std::string> header;
  for (const auto& item : rows.at(0).items()) header.push_back(item.key());
  CsvWriter csv(header, {"cor cfd compare: one row per restitution; numbers are each run's summary.json values",
                         "vy_centre/vy_wall: time-averaged particle vz over the central bin(s) and the two wall bins "
                         "at each profile height (m above the floor)"});
  for (const ordered_json& row : rows) {
    std::vector<std::string> fields;
    for (const std::string& key : header) fields.push_back(as_text(row[key]));
    csv.add_row(fields);
  }
  csv.save(path);
}

std::string sig(const ordered_json& row, const std::string& key, int digits = 4) {
  const std::string text = row.value(key, "");
  return text.empty() ? "-" : format_sig(parse_double(text, key), digits);
}

std::string load_average() {
  double load[3];
  if (getloadavg(load, 3) != 3) return "unknown";
  return format_sig(load[0], 3) + " / " + format_sig(load[1], 3) + " / " + format_sig(load[2], 3);
}

void save_comparison_markdown(const fs::path& path, const ordered_json& rows, const std::vector<double>& heights,
                              const std::string& case_name, const std::string& load_at_start) {
  std::ostringstream md;
  md << "# Restitution comparison: " << case_name << "\n\n| run | status | expansion | dp mean (Pa) | dp std (Pa) | dp / W "
        "| KE transl. (J) | KE rot. (J) |";
  for (double h : heights) md << " v_z centre / wall at " << format_sig(h, 3) << " m (m/s) |";
  md << " wall (s) |\n|---|---|---|---|---|---|---|---|";
  for (size_t h = 0; h <= heights.size(); ++h) md << "---|";
  md << "\n";
  for (const ordered_json& row : rows) {
    md << "| " << row["restitution"].get<std::string>() << " | " << row["status"].get<std::string>()
       << (row["reused"].get<bool>() ? " (reused)" : "") << " | " << sig(row, "bed_expansion_ratio") << " | "
       << sig(row, "dp_mean_Pa") << " | " << sig(row, "dp_std_Pa") << " | " << sig(row, "dp_over_weight", 3) << " | "
       << sig(row, "ke_translational_J", 3) << " | " << sig(row, "ke_rotational_J", 3) << " |";
    for (double h : heights)
      md << " " << sig(row, "vy_centre_mps_z" + format_double(h), 3) << " / " << sig(row, "vy_wall_mps_z" + format_double(h), 3)
         << " |";
    md << " " << sig(row, "wall_time_s", 3) << " |\n";
  }
  md << "\nW: buoyant bed weight per floor area. Load average (1 / 5 / 15 min) at the start: " << load_at_start
     << "; at the end: " << load_average() << ".\n";
  for (const ordered_json& row : rows)
    if (!row["error"].get<std::string>().empty())
      md << "\n" << row["run"].get<std::string>() << " failed: " << row["error"].get<std::string>() << "\n";
  write_file_atomic(path, md.str());
}

// One PNG per profile height: each run's time-averaged particle vz across the width.
void plot_comparison_profiles(const fs::path& out_dir, const std::vector<ComparedRun>& runs,
                              const std::vector<double>& heights) {
  for (double h : heights) {
    Plot plot("Time-averaged vertical particle velocity at z = " + format_sig(h, 3) + " m", "x (m)", "v_z (m/s)");
    bool any = false;
    for (size_t r = 0; r < runs.size(); ++r) {
      if (!fs::exists(runs[r].dir / "profiles.csv")) continue;
      const CsvTable p = read_csv(runs[r].dir / "profiles.csv");
      std::vector<double> x, v;
      for (size_t i = 0; i < p.size(); ++i)
        if (p.number(i, p.column("height_m")) == h && std::isfinite(p.number(i, p.column("vy_mps"))))
          x.push_back(p.number(i, p.column("x_m"))), v.push_back(p.number(i, p.column("vy_mps")));
      if (x.empty()) continue;
      plot.line(x, v, palette(r), runs[r].restitution);
      any = true;
    }
    if (!any) continue;
    plot.horizontal_line(0, palette(7));
    plot.save_png(out_dir / ("comparison_profiles_z" + format_double(h) + "m.png"));
  }
}

void report_run(const ComparedRun& run, size_t done, size_t total) {
  if (stderr_is_terminal()) std::fprintf(stderr, "\r\033[K"), std::fflush(stderr);  // off the progress line
  if (!run.error.empty()) {
    std::printf("[%zu/%zu] %s: FAILED: %s\n", done, total, run.name.c_str(), run.error.c_str());
  } else {
    const auto at = [&](const char* key) { return number_or_nan(run.summary.value(key, json())); };
    std::printf("[%zu/%zu] %s: ok%s, expansion %.3f, dp %.1f +- %.1f Pa, %.0f s wall\n", done, total, run.name.c_str(),
                run.reused ? " (reused)" : "", at("bed_expansion_ratio"), at("dp_mean_Pa"), at("dp_std_Pa"),
                at("wall_time_s"));
  }
  std::fflush(stdout);
}

// Starts the runs `jobs` at a time and collects each as it ends (polling only our own children).
void run_all(const RestitutionComparison& cmp, std::vector<ComparedRun>& runs) {
  const size_t total = runs.size();
  size_t done = 0, next = 0;
  std::vector<size_t> running;
  const bool show_child_progress = cmp.jobs == 1 && !cmp.quiet && stderr_is_terminal();
  Progress bar("compare", total, !cmp.quiet && !show_child_progress, "runs");
  for (ComparedRun& r : runs)
    if (r.reused) {
      r.summary = *read_json(r.dir / "summary.json");
      if (!cmp.quiet) report_run(r, ++done, total);
    }
  while (done < total) {
    while (running.size() < static_cast<size_t>(cmp.jobs) && next < total) {
      ComparedRun& r = runs[next];
      if (!r.reused) {
        try {
          prepare_folder(cmp, r);
          if (show_child_progress) std::printf("%s: running\n", r.name.c_str()), std::fflush(stdout);
          r.pid = start_run(cmp, r, show_child_progress);
          running.push_back(next);
        } catch (const std::exception& e) {  // a folder or process that cannot be made fails this run only
          r.error = e.what();
          if (!cmp.quiet) report_run(r, done + 1, total);
          bar.update(++done);
        }
      }
      ++next;
    }
    for (auto it = running.begin(); it != running.end();) {
      int status = 0;
      if (waitpid(runs[*it].pid, &status, WNOHANG) != runs[*it].pid) {
        ++it;
        continue;
      }
      collect(runs[*it], status);
      if (!cmp.quiet) report_run(runs[*it], ++done, total);
      else ++done;
      bar.update(done);
      it = running.erase(it);
    }
    if (done < total) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  bar.finish();
}

}  // namespace

std::string restitution_run_name(const std::string& restitution) {
  std::string name = restitution;
  for (char& ch : name)
    if (ch == ':') ch = '_';
  return name;
}

std::vector<std::string> parse_restitution_list(const std::string& list, const fs::path& case_file) {
  (void)load_cfd_case(case_file);  // the case's own errors are not the list's
  std::vector<std::string> specs;
  for (const std::string& item : split(list, ',')) {
    const std::string spec = trim(item);
    if (spec.empty()) throw UsageError("--restitutions: empty entry in '" + list + "' (give constant:E or table, comma separated)");
    for (const std::string& seen : specs)
      if (restitution_run_name(seen) == restitution_run_name(spec))
        throw UsageError("--restitutions: '" + spec + "' is given twice");
    try {
      (void)load_cfd_case(case_file, spec);
    } catch (const std::exception& e) {
      throw UsageError("--restitutions: '" + spec + "': " + e.what());
    }
    specs.push_back(spec);
  }
  if (specs.empty()) throw UsageError("--restitutions: no restitution given");
  return specs;
}

ordered_json compare_restitutions(const RestitutionComparison& cmp) {
  if (cmp.restitutions.empty()) throw UsageError("compare: no restitution given");
  if (cmp.jobs < 1) throw UsageError("--jobs must be >= 1");
  ensure_directory(cmp.out_dir);
  const std::string load_at_start = load_average();
  std::vector<ComparedRun> runs;
  for (const std::string& spec : cmp.restitutions) {
    ComparedRun r;
    r.restitution = spec;
    r.name = restitution_run_name(spec);
    r.dir = cmp.out_dir / r.name;
    r.reused = reusable(r, run_inputs(cmp.case_file, spec));
    runs.push_back(std::move(r));
  }
  run_all(cmp, runs);
  const std::vector<double> heights = profile_heights(runs);
  const ordered_json rows = comparison_rows(runs, heights);
  save_comparison_csv(cmp.out_dir / "comparison.csv", rows);
  save_comparison_markdown(cmp.out_dir / "comparison.md", rows, heights, cmp.case_file.stem().string(), load_at_start);
  plot_comparison_profiles(cmp.out_dir, runs, heights);
  std::string failed;
  for (const ComparedRun& r : runs)
    if (!r.error.empty()) failed += (failed.empty() ? "" : "; ") + r.name + ": " + r.error;
  if (!failed.empty()) throw Error("compare: runs failed: " + failed);
  if (!cmp.quiet) std::printf("comparison of %zu runs in %s\n", runs.size(), (cmp.out_dir / "comparison.md").c_str());
  return rows;
}

}  // namespace cor::cfd

#include "cor/dem/run.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/progress.hpp"
#include "cor/common/strings.hpp"
#include "cor/common/thread_choice.hpp"
#include "cor/dem/output.hpp"
#include "cor/dem/restitution_check.hpp"

namespace cor::dem {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

class Outputs {
 public:
  Outputs(std::filesystem::path dir, const OutputSpec& spec) : dir_(std::move(dir)), spec_(spec) {
    ensure_directory(dir_);
    if (spec_.snapshots) ensure_directory(dir_ / "snapshots");
  }

  // Steps from `step` on until the next output is due (the run goes that far in one call).
  long steps_to_next_output(long step) const {
    auto to_next = [step](long every) { return every > 0 ? every - step % every : std::numeric_limits<long>::max(); };
    return std::min(to_next(spec_.series_every), spec_.snapshots ? to_next(spec_.snapshot_every)
                                                                 : std::numeric_limits<long>::max());
  }

  void observe(const Simulation& sim, bool last) {
    if (last || sim.steps() % spec_.series_every == 0) series_.record(sim);
    const bool snapshot_due = spec_.snapshot_every > 0 ? sim.steps() % spec_.snapshot_every == 0 : sim.steps() == 0;
    if (spec_.snapshots && (last || snapshot_due) && (snapshots_.empty() || snapshots_.back().time_s != sim.time())) {
      char name[64];
      std::snprintf(name, sizeof name, "snapshots/snapshot_%09ld.h5", sim.steps());
      write_snapshot_hdf5(dir_ / name, sim);
      snapshots_.push_back({name, sim.time(), sim.size()});
      write_xdmf(dir_ / "snapshots.xdmf", snapshots_);  // the index always lists complete files only
    }
  }
  void save_series() const { series_.save(dir_ / "series.csv"); }
  const SeriesRecorder& series() const { return series_; }

 private:
  std::filesystem::path dir_;
  OutputSpec spec_;
  SeriesRecorder series_;
  std::vector<SnapshotIndexEntry> snapshots_;
};

// With threads "auto", a run probes now and then (every 2000 steps, up to every 8000 while the choice
// stays the same) whether one thread or all are faster over 200 steps and uses the faster (ThreadChoice,
// common/thread_choice.hpp, with steps as its units). All threads are kept when they took under 0.92 of
// the one-thread time. With ThreadChoice's default of 0.8 the peer settle case on the idle 2-core machine
// ran more than half of its steps on one thread (auto 12.6 s against 10.4 s on 2 threads and 14.5 s on 1:
// the 2-thread gain of its phases lies around 0.7-0.85, so many probes fell on the wrong side of 0.8),
// while a loaded machine, where one thread wins, gives 2-thread probes well above 1 (the step's barriers
// wait for a descheduled partner), which 0.92 still refuses. The all-threads half is checked every 20
// steps (was 10): each check ends the team's chunk, which costs a fork and join and an extra pass over
// the particles (the fused kick is split), a few per cent of 10 steps charged to the all-threads side.
constexpr double kRequiredGain = 0.92;
constexpr long kProbeSlice = 20;
class ThreadChooser {
 public:
  ThreadChooser(Simulation& sim, bool enabled)
      : sim_(sim), enabled_(enabled && sim.max_threads() > 1),
        choice_(0, sim.max_threads(), {200, 2000, 8000, kProbeSlice, kRequiredGain}) {}
  // Call before running from the current step on; returns how many steps may run before after().
  long before() {
    if (!enabled_) return std::numeric_limits<long>::max();
    sim_.set_active_threads(choice_.threads());
    start_ = Clock::now();
    return choice_.units_before_next();
  }
  void after(long steps) {
    if (enabled_) choice_.done(steps, seconds_since(start_));
    (sim_.threads() > 1 ? steps_on_all_ : steps_on_one_) += steps;
  }
  // The steps run on one thread and on more (summary.json: how the automatic choice went).
  nlohmann::json steps_by_threads() const { return {{"one", steps_on_one_}, {"all", steps_on_all_}}; }

 private:
  Simulation& sim_;
  bool enabled_;
  long steps_on_one_ = 0, steps_on_all_ = 0;
  ThreadChoice choice_;
  Clock::time_point start_;
};

nlohmann::json summary_of(const Case& c, const Simulation& sim, double wall_s, double setup_s, long steps_done) {
  double sum_z = 0, max_z = -1e300;
  for (const Vec3& p : sim.positions()) sum_z += p.z, max_z = std::max(max_z, p.z);
  const double n = static_cast<double>(sim.size());
  const Energies e = sim.energies();
  return {{"case", c.name},
          {"status", "completed"},
          {"particles", sim.size()},
          {"steps", steps_done},
          {"dt_s", sim.dt()},
          {"time_s", sim.time()},
          {"shortest_contact_time_s", sim.shortest_contact_time()},
          {"threads", sim.threads()},
          {"wall_s", wall_s},
          {"setup_s", setup_s},
          {"particle_steps_per_s", wall_s > 0 ? n * static_cast<double>(steps_done) / wall_s : 0.0},
          {"final_mean_z_m", n > 0 ? sum_z / n : 0.0},
          {"final_max_z_m", n > 0 ? max_z : 0.0},
          {"final_kinetic_translational_J", e.translational_J},
          {"final_kinetic_rotational_J", e.rotational_J},
          {"neighbor_builds", sim.neighbor_builds()},
          {"removed_particles", sim.removed_particles()},
          {"restitution", sim.restitution().description()},
          {"restitution_usage", usage_json(sim.restitution().usage())}};
}

void save_summary(const nlohmann::json& summary, const std::filesystem::path& dir, const RunOptions& options) {
  const std::string text = summary.dump(2) + "\n";
  write_file_atomic(dir / "summary.json", text);
  if (options.summary) write_file_atomic(*options.summary, text);
}

}  // namespace

void check_step_count(long steps, long max_steps, double dt_s, const std::string& what) {
  if (steps <= max_steps) return;
  throw Error(what + " needs " + (steps == std::numeric_limits<long>::max() ? std::string("more than 9e18") : format_sig(static_cast<double>(steps), 3)) +
              " steps of dt = " + format_sig(dt_s, 3) + " s, more than the limit of " + format_sig(static_cast<double>(max_steps), 3) +
              " (dt follows the contact law's shortest contact time: check its stiffness (lsd: k_n) and dt_s; --max-steps N runs it anyway)");
}

nlohmann::json run_case(Case c, const RunOptions& options) {
  const Clock::time_point setup_start = Clock::now();
  Simulation sim(std::move(c.setup));
  const double wanted = c.steps > 0 ? static_cast<double>(c.steps) : std::ceil(*c.duration_s / sim.dt() - 1e-9);
  check_step_count(wanted > 9e18 ? std::numeric_limits<long>::max() : static_cast<long>(wanted), options.max_steps, sim.dt(),
                   "case " + c.name);
  const long steps = static_cast<long>(wanted);
  if (options.progress)
    std::fprintf(stderr, "dem %s: %ld steps of dt = %s s (shortest contact %s s)\n", c.name.c_str(), steps,
                 format_sig(sim.dt(), 4).c_str(), format_sig(sim.shortest_contact_time(), 4).c_str());
  Outputs outputs(options.out_dir, c.output);
  outputs.observe(sim, false);
  const double setup_s = seconds_since(setup_start);

  Progress progress("dem " + c.name, static_cast<size_t>(steps), options.progress, "steps");
  const Clock::time_point start = Clock::now();
  long done = 0;
  ThreadChooser chooser(sim, c.setup_threads_auto);
  try {
    // The simulation runs in chunks up to the next output, probe or progress update: its thread team
    // lives for a whole chunk.
    constexpr long kProgressEvery = 1024;
    while (done < steps) {
      const long chunk = std::min({steps - done, chooser.before(), outputs.steps_to_next_output(done),
                                   kProgressEvery - done % kProgressEvery});
      sim.run(chunk);
      chooser.after(chunk);
      done += chunk;
      outputs.observe(sim, done == steps);
      progress.update(static_cast<size_t>(done));
    }
  } catch (const Error& e) {
    progress.finish();
    nlohmann::json summary = summary_of(c, sim, seconds_since(start), setup_s, sim.steps());
    summary["status"] = "failed";
    summary["error"] = e.what();
    outputs.save_series();
    save_summary(summary, options.out_dir, options);
    throw;
  }
  progress.finish();
  const double wall_s = seconds_since(start);
  outputs.save_series();
  nlohmann::json summary = summary_of(c, sim, wall_s, setup_s, done);
  summary["steps_by_threads"] = chooser.steps_by_threads();
  save_summary(summary, options.out_dir, options);
  return summary;
}

}  // namespace cor::dem

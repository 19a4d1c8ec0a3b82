// cor track-batch MANIFEST.csv --out DIR: every experiment of a manifest into one dataset.
#include <algorithm>
#include <CLI/CLI.hpp>
#include <cstdio>

#include "cor/common/error.hpp"
#include "cor/common/progress.hpp"
#include "cor/fitting/materials.hpp"
#include "cor/tracker/batch.hpp"

namespace {
struct BatchArgs {
  std::string manifest, out;
  int parallel = 2;
  bool force = false, quiet = false;
  std::string mode = "subtract", materials;
};

// Experiments whose materials the fit could not use are refused before tracking, by manifest line.
std::vector<std::string> unknown_materials(const std::vector<cor::tracker::Experiment>& experiments,
                                           const std::string& materials_file) {
  auto db = cor::fitting::MaterialDatabase::bundled();
  if (!materials_file.empty()) db.merge(cor::fitting::MaterialDatabase::load(materials_file));
  std::vector<std::string> problems;
  for (const auto& e : experiments)
    for (const auto& name : {e.particle, e.plate})
      if (!db.contains(name))
        problems.push_back(e.manifest_line + ": unknown material '" + name + "' (add it with --materials FILE)");
  return problems;
}

void run_track_batch(const BatchArgs& args) {
  using namespace cor::tracker;
  auto experiments = read_manifest(args.manifest);
  auto problems = unknown_materials(experiments, args.materials);
  if (!problems.empty()) {
    std::string text;
    for (const auto& p : problems) text += "\n  " + p;
    throw cor::Error(args.manifest + ": materials not in the database:" + text);
  }
  BatchOptions options;
  options.parallel = args.parallel;
  options.force = args.force;
  // The experiments run in parallel; cores left over when there are fewer experiments than workers go
  // to each experiment's own tracking (the results do not depend on it).
  const int concurrent = std::max(1, std::min(args.parallel, static_cast<int>(experiments.size())));
  options.track.threads = std::max(1, args.parallel / concurrent);
  if (args.mode == "thesis")
    options.track = TrackOptions::thesis_mode(options.track);
  else if (args.mode != "subtract")
    throw cor::UsageError("--mode must be subtract or thesis");
  cor::Progress progress("track-batch", experiments.size(), !args.quiet, "experiments");
  options.on_done = [&](const ExperimentOutcome& o, size_t done, size_t) {
    progress.update(done);
    if (!o.ok) {
      progress.finish();
      std::fprintf(stderr, "cor track-batch: experiment '%s' (%s) FAILED: %s\n", o.experiment.name.c_str(),
                   o.experiment.manifest_line.c_str(), o.error.c_str());
    }
  };
  BatchResult result = run_batch(experiments, args.out, options);
  progress.finish();
  write_dataset_csv(result, std::filesystem::path(args.out) / "dataset.csv");
  write_dataset_hdf5(result, std::filesystem::path(args.out) / "dataset.h5");
  std::printf("%-28s %-10s %-10s %7s %8s %s\n", "experiment", "particle", "plate", "bounces", "status", "COR");
  for (const auto& o : result.outcomes) {
    std::string cors;
    for (const auto& b : o.bounces)
      if (b.measured) cors += (cors.empty() ? "" : " ") + std::to_string(b.cor).substr(0, 6);
    std::printf("%-28s %-10s %-10s %7zu %8s %s\n", o.experiment.name.c_str(), o.experiment.particle.c_str(),
                o.experiment.plate.c_str(), o.bounces.size(), o.ok ? (o.skipped ? "skipped" : "ok") : "FAILED",
                cors.c_str());
  }
  std::printf("dataset: %s/dataset.csv (and dataset.h5)\n", args.out.c_str());
  if (result.failed())
    throw cor::Error(std::to_string(result.failed()) + " of " + std::to_string(experiments.size()) +
                     " experiments failed (see above)");
}
}  // namespace

void register_track_batch(CLI::App& app) {
  auto args = std::make_shared<BatchArgs>();
  auto* cmd = app.add_subcommand("track-batch", "Track every experiment of a manifest into one bounce dataset");
  cmd->add_option("manifest", args->manifest,
                  "CSV: source,particle,plate,diameter_mm,temperature_C|temperature_K,fps,mm_per_px[,experiment]")
      ->required();
  cmd->add_option("--out", args->out, "Output folder: one folder per experiment and dataset.csv")->required();
  cmd->add_option("--parallel", args->parallel, "Experiments tracked at once")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--mode", args->mode, "subtract (default) or thesis")->capture_default_str();
  cmd->add_option("--materials", args->materials, "Extra material database (CSV, as data_samples/fitting/materials.csv)");
  cmd->add_flag("--force", args->force, "Re-track experiments whose outputs are up to date");
  cmd->add_flag("--quiet", args->quiet, "No progress display");
  cmd->callback([args] { run_track_batch(*args); });
}

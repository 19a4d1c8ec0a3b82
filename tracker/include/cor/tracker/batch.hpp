#pragma once
// Many drop tests into one dataset: a manifest (CSV) row per experiment, each tracked into its own
// folder, every bounce into DIR/dataset.csv, the fitting's input. A failed experiment is reported with
// its reason and the rest go on; an experiment already done with the same settings is skipped.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cor/tracker/track.hpp"

namespace cor::tracker {

struct Experiment {
  std::string name;  // folder under the output directory
  std::filesystem::path source;
  std::string particle, plate;
  double diameter_mm = 0;
  double temperature_K = 0;
  std::optional<double> fps, mm_per_px;
  std::string manifest_line;  // "manifest.csv:3" for messages
};

// Required columns: source, particle, plate, diameter_mm, temperature_C (or temperature_K), fps,
// mm_per_px (fps and mm_per_px may be empty). Optional: experiment (default: the source's name).
// Relative sources are relative to the manifest's folder. Throws cor::Error naming file, line and field.
std::vector<Experiment> read_manifest(const std::filesystem::path& manifest);

struct ExperimentOutcome {
  Experiment experiment;
  bool ok = false, skipped = false;
  std::string error;
  std::vector<Bounce> bounces;
};

struct BatchOptions {
  TrackOptions track;  // fps and scale per experiment come from the manifest
  int parallel = 2;
  bool force = false;  // re-track even when the outputs are up to date
  std::function<void(const ExperimentOutcome&, size_t done, size_t total)> on_done;
};

struct BatchResult {
  std::vector<ExperimentOutcome> outcomes;  // in manifest order
  size_t failed() const;
};

BatchResult run_batch(const std::vector<Experiment>& experiments, const std::filesystem::path& out,
                      const BatchOptions& options);

// The dataset columns (README "Dataset format").
void write_dataset_csv(const BatchResult& result, const std::filesystem::path& path);
// The same as HDF5: group /dataset with one array per column.
void write_dataset_hdf5(const BatchResult& result, const std::filesystem::path& path);

}  // namespace cor::tracker

#pragma once
// The fitting's input: the bounce dataset (dataset.csv, written by `cor track-batch` or by hand), one
// row per bounce. Rows that cannot be used are dropped, never fatal, and counted with their reason.
#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cor/fitting/materials.hpp"

namespace cor::fitting {

struct Observation {
  std::string experiment, particle, plate;
  double diameter_mm = 0;              // 0 when the row does not give it (Thornton then unavailable)
  std::optional<double> temperature_K;  // empty: room temperature
  double v_impact_mps = 0, cor = 0, cor_std = 0;
  double E_star_GPa = 0;               // from the row's E_star_GPa or Eq. 61 on the materials
  bool E_star_from_row = false;        // then particle/plate are labels only
  std::string where;                   // "file:line"
  bool flagged = false;                // the flags field is not empty (used unless --exclude-flag names it)
};

struct DatasetOptions {
  std::vector<std::string> exclude_flags;  // rows whose flags field holds one of these words are dropped
  double cor_std_floor = 0;                // cor_std below it is raised to it (0: none)
};

struct Dataset {
  std::vector<Observation> rows;
  size_t rows_read = 0;
  std::map<std::string, size_t> dropped;  // reason -> count
  std::map<std::string, std::string> first_dropped_at;  // reason -> "file:line" of the first such row
  size_t cor_std_filled = 0;  // rows without a usable cor_std, given the median of the others
  size_t cor_std_floored = 0; // rows whose cor_std was raised to DatasetOptions::cor_std_floor
  size_t flagged_kept = 0;    // rows with a non-empty flags field that were used (not excluded)
  std::string source_name;

  size_t dropped_total() const;
};

// Required columns: particle, plate, v_impact_mps, cor; the others of dataset.csv are optional
// (E_star_GPa overrides the materials). Throws cor::Error only when the file cannot be read or a required
// column is missing.
Dataset load_dataset(const std::filesystem::path& path, const MaterialDatabase& materials,
                     const DatasetOptions& options = {});
Dataset parse_dataset(const std::string& csv_text, const std::string& source_name,
                      const MaterialDatabase& materials, const DatasetOptions& options = {});

// The dataset columns in order, for writers.
const std::vector<std::string>& dataset_columns();

}  // namespace cor::fitting

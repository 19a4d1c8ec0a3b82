#pragma once
// Runs a case with its outputs: series.csv, snapshots/*.h5 + snapshots.xdmf, summary.json. When the run
// fails (a particle leaves the domain, a value turns non-finite) everything written so far stays complete
// and readable, the summary says "failed" with the reason, and the error is rethrown.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "cor/dem/case.hpp"

namespace cor::dem {

struct RunOptions {
  std::filesystem::path out_dir;                 // where the outputs go
  std::optional<std::filesystem::path> summary;  // extra copy of summary.json
  bool progress = true;
};

nlohmann::json run_case(Case c, const RunOptions& options);

}  // namespace cor::dem

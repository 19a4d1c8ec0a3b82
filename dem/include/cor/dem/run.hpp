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
  // A run needing more steps than this is refused before it starts (an absurd stiffness or time step makes
  // a short run take days); raise it to run one anyway.
  long max_steps = kDefaultMaxSteps;
  static constexpr long kDefaultMaxSteps = 100'000'000;
};

// Throws cor::Error stating the step count and what sets it when steps > max_steps.
void check_step_count(long steps, long max_steps, double dt_s, const std::string& what);

nlohmann::json run_case(Case c, const RunOptions& options);

}  // namespace cor::dem

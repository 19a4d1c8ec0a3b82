#pragma once
// Runs a CFD-DEM case: the DEM part settles without gas, then gas and particles run coupled. Outputs in the
// output folder: series.csv (bed height, expansion, pressure drop, kinetic energies per particle, step
// ratio, pressure-solve iterations, particles lost), profiles.csv (time-averaged vertical particle velocity
// across the width at each profile height, central slab in depth), summary.json, pressure_drop.png,
// profiles.png and settled.csv (the bed after settling, a positions file for `insert: file`). Every file
// is written atomically; when the run fails (a solver error, too many particles lost through the outlet)
// the series and summary so far are written, the summary says "failed" with the reason, and the error is
// rethrown.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cor/cfd/case.hpp"

namespace cor::cfd {

struct CfdRunOptions {
  std::filesystem::path out_dir;
  bool progress = true;
};

nlohmann::json run_cfd_case(const CfdCase& c, const CfdRunOptions& options);

// A case file run from the command line: `cor cfd run CASE` and `cor dem run CASE` (for a case with a gas
// section) both come here, so the two commands cannot drift apart.
struct CaseFileRun {
  std::filesystem::path case_file;
  std::filesystem::path out_dir;  // empty: out/cfd/<case name>
  std::filesystem::path summary;  // non-empty: a copy of summary.json here
  std::optional<std::string> restitution;  // "constant:E" or "table" replaces the case's
  int threads = 0;                         // > 0: the DEM's thread count (the case's otherwise)
  bool quiet = false;                      // no progress bars, no report line
};

// True when the file is a JSON object with a "gas" section (a CFD-DEM case, not a DEM-only one). A file
// that is not valid JSON gives false, so that the DEM loader reports the parse error.
bool is_cfd_case_file(const std::filesystem::path& case_file);

// Loads, runs (run_cfd_case), writes the summary copy and prints the one-line report. Throws like
// run_cfd_case: a failed run has written its outputs first.
nlohmann::json run_cfd_case_file(const CaseFileRun& run);

}  // namespace cor::cfd

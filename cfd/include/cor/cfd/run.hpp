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

#include "cor/cfd/case.hpp"

namespace cor::cfd {

struct CfdRunOptions {
  std::filesystem::path out_dir;
  bool progress = true;
};

nlohmann::json run_cfd_case(const CfdCase& c, const CfdRunOptions& options);

}  // namespace cor::cfd

#pragma once
// `cor dem run CASE --ensemble N` and `cor cfd run CASE --ensemble N`: the measurement's uncertainty
// carried into a run. The case runs once on the table's best fit (OUT/best) and once on each of N of its
// bootstrap replicates (OUT/replicate_<i>); OUT/summary.json is the best fit's summary with, for every
// number in the runs' summaries, KEY_p025, KEY_p50 and KEY_p975 over the replicates (and
// OUT/ensemble.csv, a row per run).
#include <functional>
#include <nlohmann/json.hpp>

#include "cor/cfd/run.hpp"

namespace cor::cfd {

// run_one runs one case file run (a DEM-only or a CFD-DEM case) and returns its summary. Throws cor::Error
// when the case's restitution is not a table with replicates, or a run fails.
nlohmann::json run_case_file_ensemble(const CaseFileRun& run, const std::function<nlohmann::json(const CaseFileRun&)>& run_one);

}  // namespace cor::cfd

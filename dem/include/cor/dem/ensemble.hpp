#pragma once
// The measurement's uncertainty carried into a run: the same case on N bootstrap replicates of the
// coefficient table (CoefficientTable::replicate), each output summarised by its 2.5 %, 50 % and 97.5 %
// values over the replicates.
#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "cor/fitting/fit.hpp"

namespace cor::dem {

using fitting::percentiles_025_50_975;

// For every number at the top level of all the runs' summaries (and one level down, "a.b"): the keys
// KEY_p025, KEY_p50, KEY_p975; "replicates": the number of runs.
nlohmann::json ensemble_summary(const std::vector<nlohmann::json>& runs);

// The replicate indices an ensemble of `wanted` runs uses from a table with `available` replicates
// (evenly spread over them); throws cor::Error when the table has none or fewer than wanted.
std::vector<size_t> ensemble_replicates(size_t wanted, size_t available, const std::filesystem::path& table);

}  // namespace cor::dem

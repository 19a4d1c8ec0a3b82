#include "cor/dem/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "cor/common/error.hpp"
#include "cor/fitting/fit.hpp"

namespace cor::dem {

namespace {

void collect(const nlohmann::json& j, const std::string& prefix, int depth, std::map<std::string, std::vector<double>>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix + it.key();
    if (it->is_number() && !it->is_boolean()) out[key].push_back(it->get<double>());
    else if (it->is_object() && depth == 0) collect(*it, key + ".", 1, out);
  }
}

}  // namespace

nlohmann::json ensemble_summary(const std::vector<nlohmann::json>& runs) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& run : runs) collect(run, "", 0, values);
  nlohmann::json out = {{"replicates", runs.size()}};
  for (const auto& [key, v] : values) {
    if (v.size() != runs.size()) continue;  // not in every run
    const auto p = fitting::percentiles_025_50_975(v);
    out[key + "_p025"] = p[0], out[key + "_p50"] = p[1], out[key + "_p975"] = p[2];
  }
  return out;
}

std::vector<size_t> ensemble_replicates(size_t wanted, size_t available, const std::filesystem::path& table) {
  if (available == 0)
    throw Error(table.string() + " has no bootstrap replicates (fit it with `cor fit --bootstrap N` to keep them)");
  if (wanted == 0) throw Error("an ensemble needs at least one replicate");
  if (wanted > available)
    throw Error(table.string() + " has " + std::to_string(available) + " complete replicates, fewer than the " +
                std::to_string(wanted) + " asked for");
  std::vector<size_t> picked;
  for (size_t i = 0; i < wanted; ++i) picked.push_back(i * available / wanted);
  return picked;
}

}  // namespace cor::dem

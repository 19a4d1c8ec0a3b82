#include "cor/fitting/dataset.hpp"

#include <algorithm>
#include <cmath>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"

namespace cor::fitting {

namespace {

// A dropped row's reason; carries no file position so that equal reasons count together.
struct Drop {
  std::string reason;
};

struct Columns {
  size_t particle, plate, v, cor;
  std::optional<size_t> experiment, diameter, temperature, cor_std, flags, E_star;
};

Columns find_columns(const CsvTable& csv) {
  return {csv.column("particle"),        csv.column("plate"),          csv.column("v_impact_mps"),
          csv.column("cor"),             csv.find_column("experiment"), csv.find_column("diameter_mm"),
          csv.find_column("temperature_K"), csv.find_column("cor_std"), csv.find_column("flags"),
          csv.find_column("E_star_GPa")};
}

std::optional<double> optional_field(const CsvTable& csv, size_t row, std::optional<size_t> column,
                                     const char* name) {
  if (!column) return std::nullopt;
  try {
    return csv.optional_number(row, *column);
  } catch (const Error&) {
    throw Drop{std::string(name) + " is not a number"};
  }
}

double required_field(const CsvTable& csv, size_t row, size_t column, const char* name) {
  auto value = optional_field(csv, row, column, name);
  if (!value) throw Drop{std::string(name) + " is empty"};
  if (!std::isfinite(*value)) throw Drop{std::string(name) + " is not finite (NaN/inf)"};
  return *value;
}

void check_flags(const CsvTable& csv, size_t row, const Columns& c, const DatasetOptions& options) {
  if (!c.flags || options.exclude_flags.empty()) return;
  for (const auto& raw : split(csv.field(row, *c.flags), ';'))
    for (const auto& word : split(trim(raw), '|'))
      if (std::find(options.exclude_flags.begin(), options.exclude_flags.end(), trim(word)) != options.exclude_flags.end())
        throw Drop{"flag '" + trim(word) + "' excluded"};
}

double resolve_E_star(const std::string& particle, const std::string& plate, std::optional<double> given,
                      const MaterialDatabase& materials) {
  if (given) {
    if (!std::isfinite(*given) || *given <= 0) throw Drop{"E_star_GPa is not a positive number"};
    return *given;
  }
  for (const auto* name : {&particle, &plate})
    if (!materials.contains(*name)) throw Drop{"unknown material '" + *name + "' and no E_star_GPa"};
  return effective_modulus_GPa(materials.get(particle), materials.get(plate));
}

Observation read_row(const CsvTable& csv, size_t row, const Columns& c, const MaterialDatabase& materials,
                     const DatasetOptions& options) {
  check_flags(csv, row, c, options);
  Observation o;
  o.where = csv.where(row);
  o.particle = trim(csv.field(row, c.particle));
  o.plate = trim(csv.field(row, c.plate));
  if (o.particle.empty() || o.plate.empty()) throw Drop{"particle or plate is empty"};
  if (c.experiment) o.experiment = csv.field(row, *c.experiment);
  o.v_impact_mps = required_field(csv, row, c.v, "v_impact_mps");
  o.cor = required_field(csv, row, c.cor, "cor");
  if (o.v_impact_mps <= 0) throw Drop{"impact speed <= 0"};
  if (o.cor > 1) throw Drop{"COR > 1"};
  if (o.cor <= 0) throw Drop{"COR <= 0"};
  o.temperature_K = optional_field(csv, row, c.temperature, "temperature_K");
  if (o.temperature_K && !(std::isfinite(*o.temperature_K) && *o.temperature_K > 0))
    throw Drop{"temperature_K is not a positive number"};
  o.diameter_mm = optional_field(csv, row, c.diameter, "diameter_mm").value_or(0);
  if (!std::isfinite(o.diameter_mm) || o.diameter_mm < 0) o.diameter_mm = 0;
  o.cor_std = optional_field(csv, row, c.cor_std, "cor_std").value_or(0);
  const auto E_star = optional_field(csv, row, c.E_star, "E_star_GPa");
  o.E_star_from_row = E_star.has_value();
  o.E_star_GPa = resolve_E_star(o.particle, o.plate, E_star, materials);
  o.flagged = c.flags && !trim(csv.field(row, *c.flags)).empty();
  return o;
}

// A row without a usable cor_std gets the median of the others, so that it neither dominates the
// weighted fit (sigma -> 0) nor vanishes from it; with no cor_std at all every row weighs the same.
void fill_missing_cor_std(Dataset& d) {
  std::vector<double> given;
  for (const auto& o : d.rows)
    if (std::isfinite(o.cor_std) && o.cor_std > 0) given.push_back(o.cor_std);
  double fill = 1.0;
  if (!given.empty()) {
    std::nth_element(given.begin(), given.begin() + static_cast<long>(given.size() / 2), given.end());
    fill = given[given.size() / 2];
  }
  for (auto& o : d.rows)
    if (!(std::isfinite(o.cor_std) && o.cor_std > 0)) o.cor_std = fill, ++d.cor_std_filled;
}

}  // namespace

size_t Dataset::dropped_total() const {
  size_t total = 0;
  for (const auto& entry : dropped) total += entry.second;
  return total;
}

Dataset parse_dataset(const std::string& csv_text, const std::string& source_name, const MaterialDatabase& materials,
                      const DatasetOptions& options) {
  const CsvTable csv = parse_csv(csv_text, source_name);
  const Columns columns = find_columns(csv);
  Dataset d;
  d.source_name = source_name;
  d.rows_read = csv.size();
  for (size_t row = 0; row < csv.size(); ++row) {
    try {
      d.rows.push_back(read_row(csv, row, columns, materials, options));
      d.flagged_kept += d.rows.back().flagged;
    } catch (const Drop& drop) {
      if (d.dropped[drop.reason]++ == 0) d.first_dropped_at[drop.reason] = csv.where(row);
    }
  }
  fill_missing_cor_std(d);
  if (!(options.cor_std_floor >= 0) || !std::isfinite(options.cor_std_floor))
    throw Error("cor_std floor must be a finite number >= 0, got " + format_sig(options.cor_std_floor));
  for (auto& o : d.rows)
    if (o.cor_std < options.cor_std_floor) o.cor_std = options.cor_std_floor, ++d.cor_std_floored;
  return d;
}

Dataset load_dataset(const std::filesystem::path& path, const MaterialDatabase& materials,
                     const DatasetOptions& options) {
  return parse_dataset(read_text_file(path), path.string(), materials, options);
}

const std::vector<std::string>& dataset_columns() {
  static const std::vector<std::string> kColumns = {
      "experiment", "source", "particle", "plate", "diameter_mm", "temperature_K", "bounce",
      "t_impact_s", "v_impact_mps", "v_rebound_mps", "cor", "cor_std", "flags", "E_star_GPa"};
  return kColumns;
}

}  // namespace cor::fitting

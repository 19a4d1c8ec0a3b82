#include "cor/fitting/materials.hpp"

#include <cmath>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"

namespace cor::fitting {

// Defined in the file CMake generates from data_samples/fitting/materials.csv.
extern const char* const kBundledMaterialsCsv;

namespace {

std::string joined_sources(const CsvTable& csv, size_t row) {
  static constexpr const char* kSourceColumns[][2] = {{"source_E_nu", "E,nu"},
                                                      {"source_density", "density"},
                                                      {"source_yield", "yield"},
                                                      {"source_T_melt", "T_melt"},
                                                      {"note", "note"}};
  std::string text;
  for (const auto& [column, label] : kSourceColumns) {
    auto index = csv.find_column(column);
    if (!index || csv.field(row, *index).empty()) continue;
    if (!text.empty()) text += "; ";
    text += std::string(label) + ": " + csv.field(row, *index);
  }
  if (auto plain = csv.find_column("source"); plain && !csv.field(row, *plain).empty())
    text = csv.field(row, *plain) + (text.empty() ? "" : "; " + text);
  return text;
}

void require_positive(double value, const char* what, const std::string& where) {
  if (!std::isfinite(value) || value <= 0) throw Error(where + ": " + what + " must be a positive number");
}

void validate(const Material& m, const std::string& where) {
  if (m.name.empty()) throw Error(where + ": empty material name");
  require_positive(m.E_GPa, "E_GPa", where);
  require_positive(m.density_kg_m3, "density_kg_m3", where);
  require_positive(m.yield_strength_MPa, "yield_strength_MPa", where);
  require_positive(m.T_melt_K, "T_melt_K", where);
  if (!std::isfinite(m.poisson) || m.poisson < 0 || m.poisson >= 0.5)
    throw Error(where + ": poisson must be in [0, 0.5)");
}

}  // namespace

MaterialDatabase MaterialDatabase::parse(const std::string& csv_text, const std::string& source_name) {
  CsvTable csv = parse_csv(csv_text, source_name);
  const size_t name = csv.column("name"), E = csv.column("E_GPa"), nu = csv.column("poisson"),
               rho = csv.column("density_kg_m3"), yield = csv.column("yield_strength_MPa"),
               melt = csv.column("T_melt_K");
  MaterialDatabase db;
  for (size_t row = 0; row < csv.size(); ++row) {
    Material m{csv.field(row, name), csv.number(row, E),     csv.number(row, nu), csv.number(row, rho),
               csv.number(row, yield), csv.number(row, melt), joined_sources(csv, row)};
    validate(m, csv.where(row));
    db.materials_[m.name] = std::move(m);
  }
  return db;
}

MaterialDatabase MaterialDatabase::bundled() { return parse(kBundledMaterialsCsv, "bundled materials.csv"); }

MaterialDatabase MaterialDatabase::load(const std::filesystem::path& path) {
  return parse(read_text_file(path), path.string());
}

void MaterialDatabase::merge(const MaterialDatabase& other) {
  for (const auto& [name, material] : other.materials_) materials_[name] = material;
}

void MaterialDatabase::add(Material material) {
  validate(material, "material '" + material.name + "'");
  std::string key = material.name;
  materials_[key] = std::move(material);
}

const Material& MaterialDatabase::get(const std::string& name) const {
  auto found = materials_.find(name);
  if (found != materials_.end()) return found->second;
  std::string known;
  for (const auto& entry : materials_) known += (known.empty() ? "" : ", ") + entry.first;
  throw Error("unknown material '" + name + "' (known: " + known + ")");
}

std::vector<std::string> MaterialDatabase::names() const {
  std::vector<std::string> out;
  for (const auto& entry : materials_) out.push_back(entry.first);
  return out;
}

double effective_modulus_GPa(double E1_GPa, double nu1, double E2_GPa, double nu2) {
  return 1.0 / ((1.0 - nu1 * nu1) / E1_GPa + (1.0 - nu2 * nu2) / E2_GPa);
}

double effective_modulus_GPa(const Material& a, const Material& b) {
  return effective_modulus_GPa(a.E_GPa, a.poisson, b.E_GPa, b.poisson);
}

}  // namespace cor::fitting

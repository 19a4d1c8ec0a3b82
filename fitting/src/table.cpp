#include "cor/fitting/table.hpp"

#include <cmath>
#include <limits>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"
#include "thesis_pairs.hpp"

namespace cor::fitting {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kFormatVersion = 1;

// Table 3.13: the speeds of every drop test behind Table 6.2 (0.09 m/s, Aman et al., to 5.52 m/s, the
// thesis's own tests). The thesis gives no range per band, so each band gets the whole range.
constexpr Range kThesisSpeedRange{0.09, 5.52};

Band thesis_band(double lo, double hi, std::array<double, 9> c1_and_c3_to_c10) {
  Band band;
  band.E_star_lo_GPa = lo;
  band.E_star_hi_GPa = hi;
  band.C[0] = c1_and_c3_to_c10[0];
  band.C[1] = kNaN;
  for (size_t k = 1; k < 9; ++k) band.C[k + 1] = c1_and_c3_to_c10[k];
  band.fitted_v_mps = kThesisSpeedRange;
  band.fit = {{"source", "thesis Table 6.2"}};
  return band;
}


nlohmann::json range_json(const std::optional<Range>& r) {
  if (!r) return nullptr;
  return nlohmann::json::array({r->lo, r->hi});
}

const nlohmann::json& member(const nlohmann::json& obj, const std::string& key, const std::string& where) {
  if (!obj.is_object()) throw Error(where + ": expected an object");
  auto found = obj.find(key);
  if (found == obj.end()) throw Error(where + ": missing \"" + key + "\"");
  return *found;
}

double number(const nlohmann::json& obj, const std::string& key, const std::string& where) {
  const auto& value = member(obj, key, where);
  if (!value.is_number()) throw Error(where + "." + key + ": expected a number");
  double x = value.get<double>();
  if (!std::isfinite(x)) throw Error(where + "." + key + ": not a finite number");
  return x;
}

std::optional<Range> optional_range(const nlohmann::json& obj, const std::string& key, const std::string& where) {
  auto found = obj.find(key);
  if (found == obj.end() || found->is_null()) return std::nullopt;
  if (!found->is_array() || found->size() != 2 || !(*found)[0].is_number() || !(*found)[1].is_number())
    throw Error(where + "." + key + ": expected [lo, hi]");
  Range r{(*found)[0].get<double>(), (*found)[1].get<double>()};
  if (!(r.lo <= r.hi)) throw Error(where + "." + key + ": lo > hi");
  return r;
}

nlohmann::json band_json(const Band& band) {
  nlohmann::json j = {{"E_star_lo_GPa", band.E_star_lo_GPa}, {"E_star_hi_GPa", band.E_star_hi_GPa}};
  for (size_t k = 0; k < band.C.size(); ++k)
    if (k != 1) j[coefficient_name(static_cast<int>(k) + 1)] = band.C[k];
  j["fitted_v_mps"] = range_json(band.fitted_v_mps);
  j["fitted_E_star_GPa"] = range_json(band.fitted_E_star_GPa);
  j["fit"] = band.fit;
  return j;
}

Band band_from_json(const nlohmann::json& j, const std::string& where) {
  Band band;
  band.E_star_lo_GPa = number(j, "E_star_lo_GPa", where);
  band.E_star_hi_GPa = number(j, "E_star_hi_GPa", where);
  for (size_t k = 0; k < band.C.size(); ++k) band.C[k] = k == 1 ? kNaN : number(j, coefficient_name(static_cast<int>(k) + 1), where);
  band.fitted_v_mps = optional_range(j, "fitted_v_mps", where);
  band.fitted_E_star_GPa = optional_range(j, "fitted_E_star_GPa", where);
  if (auto fit = j.find("fit"); fit != j.end()) band.fit = *fit;
  return band;
}

nlohmann::json factor_json(const TemperatureFactor& f) {
  return {{"material", f.material}, {"T_melt_K", f.T_melt_K}, {"A1", f.A1},
          {"A2", f.A2},             {"fitted_T_K", range_json(f.fitted_T_K)}, {"fit", f.fit}};
}

TemperatureFactor factor_from_json(const nlohmann::json& j, const std::string& where) {
  TemperatureFactor f;
  const auto& name = member(j, "material", where);
  if (!name.is_string() || name.get<std::string>().empty()) throw Error(where + ".material: expected a name");
  f.material = name.get<std::string>();
  f.T_melt_K = number(j, "T_melt_K", where);
  f.A1 = number(j, "A1", where);
  f.A2 = number(j, "A2", where);
  f.fitted_T_K = optional_range(j, "fitted_T_K", where);
  if (auto fit = j.find("fit"); fit != j.end()) f.fit = *fit;
  return f;
}

nlohmann::json pair_json(const PairLaw& p) {
  nlohmann::json j = {{"particle", p.particle}, {"plate", p.plate}, {"E_star_GPa", p.E_star_GPa},
                      {"fitted_v_mps", range_json(p.fitted_v_mps)}, {"own_law", p.own}};
  if (p.own) j["C1"] = p.C1, j["C2_star"] = p.C2_star, j["C3"] = p.C3, j["C4"] = p.C4;
  j["fit"] = p.fit;
  return j;
}

std::string text(const nlohmann::json& obj, const std::string& key, const std::string& where) {
  const auto& value = member(obj, key, where);
  if (!value.is_string() || value.get<std::string>().empty()) throw Error(where + "." + key + ": expected a name");
  return value.get<std::string>();
}

PairLaw pair_from_json(const nlohmann::json& j, const std::string& where) {
  PairLaw p;
  p.particle = text(j, "particle", where);
  p.plate = text(j, "plate", where);
  p.E_star_GPa = number(j, "E_star_GPa", where);
  p.fitted_v_mps = optional_range(j, "fitted_v_mps", where);
  if (auto own = j.find("own_law"); own != j.end()) {
    if (!own->is_boolean()) throw Error(where + ".own_law: expected true or false");
    p.own = own->get<bool>();
  }
  if (p.own) p.C1 = number(j, "C1", where), p.C2_star = number(j, "C2_star", where), p.C3 = number(j, "C3", where),
             p.C4 = number(j, "C4", where);
  if (auto fit = j.find("fit"); fit != j.end()) p.fit = *fit;
  return p;
}

template <size_t N>
nlohmann::json samples_json(const std::vector<std::vector<std::array<double, N>>>& parts) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& part : parts) {
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& r : part) {
      nlohmann::json row = nlohmann::json::array();
      for (double x : r) row.push_back(std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr));
      rows.push_back(row);
    }
    out.push_back(rows);
  }
  return out;
}

template <size_t N>
std::vector<std::vector<std::array<double, N>>> samples_from_json(const nlohmann::json& j, const std::string& key, size_t parts,
                                                                  size_t count, const std::string& where) {
  const auto& list = member(j, key, where);
  if (!list.is_array() || list.size() != parts)
    throw Error(where + "." + key + ": expected " + std::to_string(parts) + " entries (one per " + key + " entry of the table)");
  std::vector<std::vector<std::array<double, N>>> out(parts);
  for (size_t k = 0; k < parts; ++k) {
    const auto& rows = list[k];
    if (!rows.is_array() || (!rows.empty() && rows.size() != count))
      throw Error(where + "." + key + "[" + std::to_string(k) + "]: expected none or " + std::to_string(count) + " replicates");
    for (const auto& row : rows) {
      if (!row.is_array() || row.size() != N) throw Error(where + "." + key + "[" + std::to_string(k) + "]: expected rows of " + std::to_string(N) + " numbers");
      std::array<double, N> values{};
      for (size_t i = 0; i < N; ++i) values[i] = row[i].is_number() ? row[i].get<double>() : kNaN;
      out[k].push_back(values);
    }
  }
  return out;
}

nlohmann::json replicates_json(const Replicates& r) {
  return {{"count", r.count},
          {"method", "bootstrap: rows resampled with replacement within each pair (and temperature), each part refitted"},
          {"bands_columns", {"C1", "C3", "C4", "C5", "C7"}},
          {"bands", samples_json(r.bands)},
          {"temperature_columns", {"A1", "A2"}},
          {"temperature", samples_json(r.temperature)},
          {"pairs_columns", {"C1", "C2_star", "C3", "C4"}},
          {"pairs", samples_json(r.pairs)}};
}

Replicates replicates_from_json(const nlohmann::json& j, const CoefficientTable& t, const std::string& where) {
  Replicates r;
  const auto& count = member(j, "count", where);
  if (!count.is_number_unsigned()) throw Error(where + ".count: expected a whole number");
  r.count = count.get<size_t>();
  r.bands = samples_from_json<5>(j, "bands", t.bands.size(), r.count, where);
  r.temperature = samples_from_json<2>(j, "temperature", t.temperature.size(), r.count, where);
  r.pairs = samples_from_json<4>(j, "pairs", t.pairs.size(), r.count, where);
  return r;
}

template <size_t N>
bool all_finite(const std::vector<std::vector<std::array<double, N>>>& parts, size_t i) {
  for (const auto& part : parts)
    if (!part.empty())
      for (double x : part[i])
        if (!std::isfinite(x)) return false;
  return true;
}

void validate_band(const Band& b, const std::string& where) {
  if (!(b.E_star_lo_GPa >= 0 && b.E_star_lo_GPa < b.E_star_hi_GPa))
    throw Error(where + ": need 0 <= E_star_lo_GPa < E_star_hi_GPa");
  for (size_t k = 0; k < b.C.size(); ++k)
    if (k != 1 && !std::isfinite(b.C[k])) throw Error(where + ": " + coefficient_name(static_cast<int>(k) + 1) + " is not finite");
  if (!(b.c(1) > 0 && b.c(1) <= 1)) throw Error(where + ": C1 must be in (0, 1]");
  if (!(b.c(3) > 0)) throw Error(where + ": C3 must be > 0");
  if (!(b.c(4) > 0)) throw Error(where + ": C4 must be > 0");
  if (!(b.c(6) > 0)) throw Error(where + ": C6 must be > 0 (ln(C6 E*))");
  if (!(b.c(8) > 0)) throw Error(where + ": C8 must be > 0 (C8^C9)");
  double denominator = std::pow(b.c(8), b.c(9)) + b.c(10);
  if (!(std::abs(denominator) > 1e-12)) throw Error(where + ": C8^C9 + C10 is zero");
}

}  // namespace

// Built by append: GCC 12 flags `"C" + std::to_string(k)` with a false -Wrestrict.
std::string coefficient_name(int k) {
  std::string name = "C";
  name += std::to_string(k);
  return name;
}

double Band::C2_star(double E_star_GPa) const {
  return (c(5) * std::log(c(6) * E_star_GPa) + c(7)) / (std::pow(c(8), c(9)) + c(10));
}

double Band::e0(double v_mps, double E_star_GPa) const {
  const double c2 = C2_star(E_star_GPa);
  return (c(1) - c2) / (1.0 + std::pow(v_mps / c(3), c(4))) + c2;
}

double TemperatureFactor::factor(double T_K) const { return -A1 * std::log(T_K / T_melt_K) + A2; }

CoefficientTable CoefficientTable::thesis_default() {
  CoefficientTable t;
  // Table 6.2: C1, C3, C4, C5, C6, C7, C8, C9, C10 per band.
  t.bands = {thesis_band(1.21, 21.07, {1.000, 0.722, 1.722, 0.077, 0.127, 0.898, 0.402, 0.112, 0.047}),
             thesis_band(21.07, 60.51, {1.000, 2.430, 2.111, 0.001, 0.673, 0.841, 0.451, 0.354, 0.458}),
             thesis_band(60.51, 140.8, {1.000, 14.324, 0.347, 0.004, 0.426, 0.103, 1.533, 0.000, 1.928}),
             thesis_band(140.8, 255.2, {1.000, 0.847, 0.756, 0.002, 0.428, 0.371, 0.501, 0.583, 0.492})};
  // Table 6.3, with the temperatures of Table 3.12 (30-310 C glass, 30-150 C polypropylene).
  t.temperature = {{"glass", 1073, 0.073, 0.91, Range{303.15, 583.15}, {{"source", "thesis Table 6.3"}}},
                   {"polypropylene", 433, 0.034, 0.99, Range{303.15, 423.15}, {{"source", "thesis Table 6.3"}}}};
  t.pairs = detail::thesis_table_pairs();
  t.metadata = {{"source", "thesis Tables 6.2 and 6.3 (Section 6.5)"},
                {"note", "speeds of Table 3.13 (0.09-5.52 m/s) taken as every band's fitted range"}};
  return t;
}

nlohmann::json CoefficientTable::to_json() const {
  nlohmann::json j;
  j["format"] = "cor.coefficient_table";
  j["format_version"] = kFormatVersion;
  j["units"] = {{"E_star", "GPa"}, {"v_impact", "m/s"}, {"temperature", "K"}, {"T_melt", "K"}};
  j["equations"] = {{"e0", "(C1 - C2*) / (1 + (v/C3)^C4) + C2*  (Eq. 64)"},
                    {"C2*", "(C5 ln(C6 E*) + C7) / (C8^C9 + C10)  (Eq. 65)"},
                    {"e", "clamp((-A1 ln(T/T_melt) + A2) e0, e_min, e_max)  (Eq. 67)"},
                    {"band", "E_star_lo_GPa < E* <= E_star_hi_GPa; outside every band: nearest band"}};
  j["e_min"] = e_min;
  j["e_max"] = e_max;
  j["bands"] = nlohmann::json::array();
  for (const auto& band : bands) j["bands"].push_back(band_json(band));
  j["temperature"] = nlohmann::json::array();
  for (const auto& f : temperature) j["temperature"].push_back(factor_json(f));
  j["pairs"] = nlohmann::json::array();
  for (const auto& p : pairs) j["pairs"].push_back(pair_json(p));
  if (replicates) j["replicates"] = replicates_json(*replicates);
  j["metadata"] = metadata;
  return j;
}

CoefficientTable CoefficientTable::from_json(const nlohmann::json& j, const std::string& source_name) {
  if (!j.is_object()) throw Error(source_name + ": expected a JSON object (a coefficient table)");
  if (auto format = j.find("format"); format != j.end() && *format != "cor.coefficient_table")
    throw Error(source_name + ": format is " + format->dump() + ", not \"cor.coefficient_table\"");
  CoefficientTable t;
  t.e_min = j.contains("e_min") ? number(j, "e_min", source_name) : kDefaultEMin;
  t.e_max = j.contains("e_max") ? number(j, "e_max", source_name) : kDefaultEMax;
  const auto& bands = member(j, "bands", source_name);
  if (!bands.is_array()) throw Error(source_name + ".bands: expected an array");
  for (size_t i = 0; i < bands.size(); ++i)
    t.bands.push_back(band_from_json(bands[i], source_name + ".bands[" + std::to_string(i) + "]"));
  if (auto temps = j.find("temperature"); temps != j.end()) {
    if (!temps->is_array()) throw Error(source_name + ".temperature: expected an array");
    for (size_t i = 0; i < temps->size(); ++i)
      t.temperature.push_back(factor_from_json((*temps)[i], source_name + ".temperature[" + std::to_string(i) + "]"));
  }
  if (auto pairs = j.find("pairs"); pairs != j.end()) {
    if (!pairs->is_array()) throw Error(source_name + ".pairs: expected an array");
    for (size_t i = 0; i < pairs->size(); ++i)
      t.pairs.push_back(pair_from_json((*pairs)[i], source_name + ".pairs[" + std::to_string(i) + "]"));
  }
  if (auto reps = j.find("replicates"); reps != j.end() && !reps->is_null())
    t.replicates = replicates_from_json(*reps, t, source_name + ".replicates");
  if (auto meta = j.find("metadata"); meta != j.end()) t.metadata = *meta;
  t.validate(source_name);
  return t;
}

CoefficientTable CoefficientTable::load_json(const std::filesystem::path& path) {
  const std::string text = read_text_file(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(path.string() + ": not valid JSON (" + e.what() + ")");
  }
  return from_json(j, path.string());
}

void CoefficientTable::save_json(const std::filesystem::path& path) const {
  validate(path.string());
  write_file_atomic(path, to_json().dump(2) + "\n");
}

void CoefficientTable::validate(const std::string& source_name) const {
  if (bands.empty()) throw Error(source_name + ": no bands");
  for (size_t i = 0; i < bands.size(); ++i) {
    validate_band(bands[i], source_name + ": band " + std::to_string(i + 1));
    if (i > 0 && bands[i].E_star_lo_GPa < bands[i - 1].E_star_hi_GPa)
      throw Error(source_name + ": band " + std::to_string(i + 1) + " overlaps or precedes band " + std::to_string(i));
  }
  for (const auto& f : temperature) {
    const std::string where = source_name + ": temperature factor '" + f.material + "'";
    if (!(f.T_melt_K > 0) || !std::isfinite(f.A1) || !std::isfinite(f.A2)) throw Error(where + ": need T_melt_K > 0 and finite A1, A2");
    if (temperature_factor(f.material) != &f) throw Error(where + ": listed twice");
  }
  for (const auto& p : pairs) {
    const std::string where = source_name + ": pair " + p.particle + "/" + p.plate;
    if (!(p.E_star_GPa > 0)) throw Error(where + ": E_star_GPa must be > 0");
    if (p.own && !(p.C1 > 0 && p.C1 <= 1 && p.C3 > 0 && p.C4 > 0 && std::isfinite(p.C2_star)))
      throw Error(where + ": its own law needs C1 in (0, 1], C3 > 0, C4 > 0 and a finite C2_star");
    if (pair(p.particle, p.plate) != &p) throw Error(where + ": listed twice");
  }
  if (!(e_min >= 0 && e_min < e_max && e_max <= 1)) throw Error(source_name + ": need 0 <= e_min < e_max <= 1");
}

double PairLaw::e0(double v_mps) const { return (C1 - C2_star) / (1.0 + std::pow(v_mps / C3, C4)) + C2_star; }

bool PairLaw::is(const std::string& a, const std::string& b) const {
  return (particle == a && plate == b) || (particle == b && plate == a);
}

const PairLaw* CoefficientTable::pair(const std::string& a, const std::string& b) const {
  for (const auto& p : pairs)
    if (p.is(a, b)) return &p;
  return nullptr;
}

size_t CoefficientTable::replicate_count() const {
  if (!replicates) return 0;
  size_t n = 0;
  for (size_t i = 0; i < replicates->count; ++i)
    n += all_finite(replicates->bands, i) && all_finite(replicates->temperature, i) && all_finite(replicates->pairs, i);
  return n;
}

CoefficientTable CoefficientTable::replicate(size_t wanted) const {
  const size_t available = replicate_count();
  if (wanted >= available)
    throw Error("replicate " + std::to_string(wanted) + " asked of a table with " + std::to_string(available) +
                " complete replicates" + (replicates ? "" : " (it has none: fit with --bootstrap N to keep them)"));
  size_t i = 0;
  for (size_t seen = 0;; ++i)
    if (all_finite(replicates->bands, i) && all_finite(replicates->temperature, i) && all_finite(replicates->pairs, i) &&
        seen++ == wanted)
      break;
  CoefficientTable t = *this;
  t.replicates.reset();
  for (size_t k = 0; k < bands.size(); ++k)
    if (!replicates->bands[k].empty()) {
      const auto& c = replicates->bands[k][i];
      Band& b = t.bands[k];
      b.C[0] = c[0], b.C[2] = c[1], b.C[3] = c[2], b.C[4] = c[3], b.C[6] = c[4];
    }
  for (size_t m = 0; m < temperature.size(); ++m)
    if (!replicates->temperature[m].empty())
      t.temperature[m].A1 = replicates->temperature[m][i][0], t.temperature[m].A2 = replicates->temperature[m][i][1];
  for (size_t p = 0; p < pairs.size(); ++p)
    if (!replicates->pairs[p].empty()) {
      const auto& c = replicates->pairs[p][i];
      t.pairs[p].C1 = c[0], t.pairs[p].C2_star = c[1], t.pairs[p].C3 = c[2], t.pairs[p].C4 = c[3];
    }
  t.metadata["replicate"] = i;
  return t;
}

std::vector<std::string> CoefficientTable::band_gaps() const {
  std::vector<std::string> gaps;
  for (size_t i = 1; i < bands.size(); ++i)
    if (bands[i].E_star_lo_GPa > bands[i - 1].E_star_hi_GPa) {
      // Built by append: GCC 12 flags `"(" + std::string` with a false -Wrestrict.
      std::string gap = "(";
      gap += format_sig(bands[i - 1].E_star_hi_GPa);
      gap += ", " + format_sig(bands[i].E_star_lo_GPa) + "] GPa between bands " + std::to_string(i) + " and " + std::to_string(i + 1);
      gaps.push_back(gap);
    }
  return gaps;
}

int CoefficientTable::band_containing(double E_star_GPa) const {
  for (size_t i = 0; i < bands.size(); ++i)
    if (bands[i].contains(E_star_GPa)) return static_cast<int>(i);
  return -1;
}

int CoefficientTable::nearest_band(double E_star_GPa, bool& outside) const {
  const int inside = band_containing(E_star_GPa);
  outside = inside < 0;
  if (!outside) return inside;
  int best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < bands.size(); ++i) {
    const double distance = E_star_GPa <= bands[i].E_star_lo_GPa ? bands[i].E_star_lo_GPa - E_star_GPa
                                                                   : E_star_GPa - bands[i].E_star_hi_GPa;
    if (distance < best_distance) best_distance = distance, best = static_cast<int>(i);
  }
  return best;
}

const TemperatureFactor* CoefficientTable::temperature_factor(const std::string& material) const {
  for (const auto& f : temperature)
    if (f.material == material) return &f;
  return nullptr;
}

std::string CoefficientTable::temperature_material_for(const std::string& material_a,
                                                       const std::string& material_b) const {
  const TemperatureFactor* a = temperature_factor(material_a);
  const TemperatureFactor* b = temperature_factor(material_b);
  if (a && b) return a->T_melt_K <= b->T_melt_K ? a->material : b->material;
  if (a) return a->material;
  if (b) return b->material;
  return "";
}

}  // namespace cor::fitting

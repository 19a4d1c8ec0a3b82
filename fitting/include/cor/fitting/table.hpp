#pragma once
// The coefficient table: the law's coefficients C1-C10 per E* band (Eqs. 64-65), the temperature factors
// A1/A2/T_melt per particle material (Eq. 67), the clamp [e_min, e_max], and what each part was fitted on.
// It is the one file handed from the fit to the DEM (JSON; layout in docs/fitting.md).
#include <array>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cor::fitting {

// A closed interval of the data a coefficient set was fitted on.
struct Range {
  double lo = 0, hi = 0;
  bool contains(double x) const { return x >= lo && x <= hi; }
};

// Defaults of the clamp applied to every e the law returns. e_max < 1 because e -> C1 = 1 as v -> 0 and a
// DEM contact with e = 1 has no damping at all (SPEC 5); e_min > 0 keeps ln(e) in the LSD damping finite.
inline constexpr double kDefaultEMin = 0.05;
inline constexpr double kDefaultEMax = 0.99;

// "C1" ... "C10".
std::string coefficient_name(int k);

struct Band {
  double E_star_lo_GPa = 0, E_star_hi_GPa = 0;  // lower edge exclusive, upper inclusive
  // C[0] = C1 ... C[9] = C10. C[1] is NaN: C2 is not a coefficient, C2*(E*) is derived by Eq. 65.
  std::array<double, 10> C{};
  std::optional<Range> fitted_v_mps;       // speeds the band was fitted on (warn outside)
  std::optional<Range> fitted_E_star_GPa;  // E* of the pairs it was fitted on
  nlohmann::json fit;                      // fit statistics and fixed parameters, free form

  double c(int k) const { return C[static_cast<size_t>(k - 1)]; }  // c(1) = C1
  bool contains(double E_star_GPa) const { return E_star_GPa > E_star_lo_GPa && E_star_GPa <= E_star_hi_GPa; }
  // Eq. 65: C2*(E*) = (C5 ln(C6 E*) + C7) / (C8^C9 + C10).
  double C2_star(double E_star_GPa) const;
  // Eq. 64: e0(v) = (C1 - C2*) / (1 + (v/C3)^C4) + C2*.
  double e0(double v_mps, double E_star_GPa) const;
};

struct TemperatureFactor {
  std::string material;
  double T_melt_K = 0, A1 = 0, A2 = 1;
  std::optional<Range> fitted_T_K;  // temperatures A1/A2 were fitted on (warn outside)
  nlohmann::json fit;
  // Eq. 67's factor: -A1 ln(T/T_melt) + A2.
  double factor(double T_K) const;
};

// A material pair the table knows by name (either order): what a band law was fitted on (own = false: the
// band's law applies, and a refit of that band reports how much it moves this pair), or a pair with its
// own logistic e0(v) = (C1 - C2*) / (1 + (v/C3)^C4) + C2* (own = true), used for that pair instead of
// its band's law (docs/fitting.md, "Refits that change only what was measured").
struct PairLaw {
  std::string particle, plate;
  double E_star_GPa = 0;
  std::optional<Range> fitted_v_mps;  // the speeds the pair was measured at
  bool own = false;
  double C1 = 1, C2_star = 0, C3 = 1, C4 = 1;  // own = true only
  nlohmann::json fit;
  double e0(double v_mps) const;
  bool is(const std::string& material_a, const std::string& material_b) const;
};

// Resampled coefficient sets (the fit's bootstrap), so that a user of the table can run the same case on
// each and see how far the measurement's own uncertainty moves the result. Entry [part][r] of replicate r;
// a part the fit held has no entries.
struct Replicates {
  size_t count = 0;
  std::vector<std::vector<std::array<double, 5>>> bands;        // [band][r]: C1, C3, C4, C5, C7
  std::vector<std::vector<std::array<double, 2>>> temperature;  // [factor][r]: A1, A2
  std::vector<std::vector<std::array<double, 4>>> pairs;        // [pair][r]: C1, C2*, C3, C4 (own laws)
};

struct CoefficientTable {
  std::vector<Band> bands;  // sorted by E*, contiguous or not, never overlapping
  std::vector<TemperatureFactor> temperature;
  std::vector<PairLaw> pairs;  // the pairs the table was fitted on, some with their own law
  std::optional<Replicates> replicates;
  double e_min = kDefaultEMin, e_max = kDefaultEMax;
  nlohmann::json metadata = nlohmann::json::object();  // units, provenance, fit summary

  // Tables 6.2 and 6.3 of the thesis: the default table.
  static CoefficientTable thesis_default();
  static CoefficientTable load_json(const std::filesystem::path& path);
  static CoefficientTable from_json(const nlohmann::json& j, const std::string& source_name);
  nlohmann::json to_json() const;
  void save_json(const std::filesystem::path& path) const;  // atomic

  // Throws cor::Error naming the first inconsistency (unsorted or overlapping bands, C3 <= 0, ...).
  void validate(const std::string& source_name) const;

  // The band holding E* (lower edge exclusive, upper inclusive), or -1.
  int band_containing(double E_star_GPa) const;
  // The band holding E*, or the nearest one when none does; `outside` says which case it was.
  int nearest_band(double E_star_GPa, bool& outside) const;
  const TemperatureFactor* temperature_factor(const std::string& material) const;
  // The documented rule for a pair (docs/fitting.md): of the two materials, those with a factor in the
  // table; if both have one, the one with the lower T_melt (it softens first: the polymer of a
  // polymer/glass pair); if neither, "" (no temperature correction).
  std::string temperature_material_for(const std::string& material_a, const std::string& material_b) const;
  // The table's entry for a pair (either order), or nullptr.
  const PairLaw* pair(const std::string& material_a, const std::string& material_b) const;
  // Replicates whose every part was fitted (a failed resample is left out), and the table with replicate
  // i's coefficients (0 <= i < replicate_count(); without replicates, none). Throws cor::Error out of range.
  size_t replicate_count() const;
  CoefficientTable replicate(size_t i) const;
  // Bands that leave a gap between them: "(21.07, 25] GPa between bands 2 and 3", one text per gap.
  std::vector<std::string> band_gaps() const;
};

}  // namespace cor::fitting

#include "cor/fitting/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "cor/common/csv.hpp"
#include "cor/common/strings.hpp"
#include "cor/fitting/dataset.hpp"
#include "cor/fitting/law.hpp"
#include "thesis_pairs.hpp"

namespace cor::fitting {

namespace {

struct SpeedSource {
  const char* reference;
  double lo, hi;
};
// Table 3.13.
constexpr SpeedSource kThisStudy{"thesis drop tests (Table 3.12)", 1.40, 5.52};
constexpr SpeedSource kMarinack{"Marinack et al. 2013", 2.15, 3.10};
constexpr SpeedSource kAman{"Aman et al. 2016", 0.09, 0.13};
constexpr SpeedSource kGorham{"Gorham and Kharaz 2000", 0.38, 1.89};
constexpr SpeedSource kCoaplen{"Coaplen et al. 2004", 0.59, 3.02};

struct PairCase {
  const char* particle;
  const char* plate;
  double E_a, nu_a, E_b, nu_b;  // Table 6.1
  std::vector<SpeedSource> speeds;
  std::vector<double> temperatures_C;  // Table 3.12 (literature pairs: room temperature, 20 C)
};

// Table 6.1's pairs with the reference whose speeds they take (Table 3.13 names the materials of each
// reference, not the pairs, so the assignment is ours). tungsten_carbide/stainless: nu = 0.18, not
// the printed 1.18. Minamoto et al. (SUJ2/SUJ2, 0.19 m/s) has no row in Table 6.1 and is left out.
std::vector<PairCase> cases() {
  const std::vector<double> room20 = {20};
  return {
      {"polypropylene", "acrylic", 1.3, 0.42, 4.41, 0.37, {kThisStudy}, {30}},
      {"polypropylene", "steel", 1.3, 0.42, 200, 0.25, {kThisStudy}, {30, 60, 90, 120, 150}},
      {"glass", "acrylic", 73, 0.25, 4.41, 0.37, {kThisStudy}, {30}},
      {"glass", "glass", 70, 0.25, 70, 0.25, {kMarinack}, room20},
      {"glass", "s7_steel", 70, 0.25, 207, 0.3, {kMarinack}, room20},
      {"glass", "steel", 73, 0.27, 200, 0.25, {kThisStudy}, {30, 100, 170, 240, 310}},
      {"aluminium_oxide", "aluminium_alloy", 314, 0.27, 70, 0.32, {kGorham}, room20},
      {"chrome_steel", "aluminium_bronze", 200, 0.3, 110, 0.31, {kCoaplen}, room20},
      {"brass", "s7_steel", 103, 0.39, 207, 0.3, {kMarinack}, room20},
      {"chrome_steel", "stainless_steel", 200, 0.3, 200, 0.3, {kMarinack, kAman}, room20},
      {"low_carbon_steel", "s7_steel", 200, 0.3, 207, 0.3, {kMarinack}, room20},
      {"s7_steel", "s7_steel", 206, 0.3, 206, 0.3, {kMarinack}, room20},
      {"tungsten_carbide", "s7_steel", 621, 0.18, 207, 0.3, {kMarinack}, room20},
      {"tungsten_carbide", "stainless_steel", 622, 0.18, 200, 0.3, {kMarinack}, room20},
  };
}

// Box-Muller on the engine's raw output: the same numbers from every standard library.
struct Noise {
  std::mt19937_64 engine;
  double uniform() { return (static_cast<double>(engine() >> 11) + 0.5) * 0x1.0p-53; }
  double gaussian() { return std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * std::numbers::pi * uniform()); }
};

// A measured COR is in (0, 1]: noise that would leave that interval is drawn again (truncated normal).
double noisy_cor(double truth, double sd, Noise& noise) {
  for (;;) {
    const double e = truth + sd * noise.gaussian();
    if (e > 0 && e <= 1) return e;
  }
}

std::vector<std::string> header_comments(const SyntheticOptions& o) {
  return {
      "SYNTHETIC DATA - not measurements. Drawn from the thesis's law (Tables 6.2 and 6.3, unclamped) with noise.",
      "Made by: cor fit --make-synthetic data_samples/fitting/synthetic_dataset.csv --synthetic-seed " + std::to_string(o.seed) +
          " --noise " + format_double(o.noise) + " (fitting/src/synthetic.cpp).",
      "True law: e = (-A1 ln(T/T_melt) + A2) * e0(v, E*) for the particle's material when Table 6.3 has it, else e0;",
      "  e0 and C2*(E*) by Eqs. 64-65 with Table 6.2's band for E* (nearest band outside them).",
      "Pairs: Table 6.1, E* recomputed by Eq. 61 from its E and nu (WC/stainless nu 0.18, not the misprinted 1.18).",
      "Speeds: " + std::to_string(o.speeds_per_pair) + " evenly spaced over the Table 3.13 range of the reference in 'source', " +
          std::to_string(o.drops_per_speed) + " drops each, each drop's speed jittered by a uniform +-2 %.",
      "Temperatures: Table 3.12 for glass/steel and polypropylene/steel (30-310 C, 30-150 C); others room temperature.",
      "Noise: cor = truth + N(0, " + format_double(o.noise) + "), redrawn while outside (0, 1] (truncated normal); cor_std = " +
          format_double(o.noise) + ". Gaussian by Box-Muller on mt19937_64.",
      "diameter_mm 4 (within Table 3.12's 3-6 mm); t_impact_s = v/g of a drop from rest; v_rebound_mps = cor * v.",
  };
}

}  // namespace

std::vector<PairLaw> detail::thesis_table_pairs() {
  std::vector<PairLaw> pairs;
  for (const auto& c : cases()) {
    PairLaw p;
    p.particle = c.particle, p.plate = c.plate;
    p.E_star_GPa = effective_modulus_GPa(c.E_a, c.nu_a, c.E_b, c.nu_b);
    Range v{c.speeds.front().lo, c.speeds.front().hi};
    for (const auto& s : c.speeds) v.lo = std::min(v.lo, s.lo), v.hi = std::max(v.hi, s.hi);
    p.fitted_v_mps = v;
    p.fit = {{"source", "thesis Table 6.1; speeds of the Table 3.13 reference assigned to the pair"}};
    pairs.push_back(p);
  }
  return pairs;
}

namespace {

CsvWriter synthetic_csv(const CoefficientTable& truth_table, const SyntheticOptions& options) {
  CoefficientTable unclamped = truth_table;
  unclamped.e_min = 0, unclamped.e_max = 1;
  for (auto& band : unclamped.bands) band.fitted_v_mps.reset();
  const RestitutionLaw truth(unclamped);
  Noise noise{std::mt19937_64(options.seed)};
  CsvWriter csv(dataset_columns(), header_comments(options));
  for (const auto& c : cases()) {
    const double E_star = effective_modulus_GPa(c.E_a, c.nu_a, c.E_b, c.nu_b);
    const std::string material = unclamped.temperature_material_for(c.particle, c.plate);
    for (double T_C : c.temperatures_C) {
      const double T_K = T_C + 273.15;
      for (const auto& source : c.speeds) {
        for (int s = 0; s < options.speeds_per_pair; ++s) {
          const double nominal = source.lo + (source.hi - source.lo) * s / std::max(1, options.speeds_per_pair - 1);
          for (int drop = 1; drop <= options.drops_per_speed; ++drop) {
            const double v = nominal * (1 + 0.02 * (2 * noise.uniform() - 1));
            const double e_true = material.empty() ? truth.e(v, E_star) : truth.e(v, E_star, T_K, material);
            const double e = noisy_cor(e_true, options.noise, noise);
            const std::string experiment = std::string(c.particle) + "-" + c.plate + "-" + format_sig(T_C, 3) + "C-v" +
                                           std::to_string(s + 1) + "-d" + std::to_string(drop);
            csv.add_row({experiment, std::string("synthetic: ") + source.reference, c.particle, c.plate, "4",
                         format_sig(T_K, 6), "1", format_sig(v / 9.81, 6), format_sig(v, 6), format_sig(e * v, 6),
                         format_sig(e, 6), format_double(options.noise), "synthetic", format_sig(E_star, 8)});
          }
        }
      }
    }
  }
  return csv;
}

}  // namespace

std::string make_synthetic_dataset(const CoefficientTable& truth, const SyntheticOptions& options) {
  return synthetic_csv(truth, options).str();
}

void write_synthetic_dataset(const std::filesystem::path& path, const CoefficientTable& truth, const SyntheticOptions& options) {
  synthetic_csv(truth, options).save(path);
}

}  // namespace cor::fitting

#pragma once
// Datasets drawn from a known law with Gaussian noise, as dataset.csv text, for the fit tests.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "cor/fitting/law.hpp"

namespace fit_test {

struct DrawnPair {
  std::string particle, plate;
  double E_star_GPa;
  double v_lo, v_hi;
  std::vector<double> temperatures_K;  // empty: one room-temperature set without temperature_K
};

// Truth: band 1 of the thesis (wide speeds so that C3 and C4 are identifiable) and Table 6.3's glass
// factor; rows carry E_star_GPa, so the material names are labels.
inline std::string draw_dataset(const std::vector<DrawnPair>& pairs, const cor::fitting::RestitutionLaw& truth, double noise,
                                int speeds, int repeats, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, noise);
  std::string csv = "experiment,particle,plate,temperature_K,v_impact_mps,cor,cor_std,E_star_GPa\n";
  for (const auto& p : pairs) {
    std::vector<double> temps = p.temperatures_K.empty() ? std::vector<double>{NAN} : p.temperatures_K;
    for (double T : temps)
      for (int s = 0; s < speeds; ++s)
        for (int r = 0; r < repeats; ++r) {
          const double v = p.v_lo + (p.v_hi - p.v_lo) * s / (speeds - 1);
          const double e = std::isnan(T) ? truth.e(v, p.E_star_GPa) : truth.e(v, p.E_star_GPa, T, p.particle);
          csv += "x," + p.particle + "," + p.plate + "," + (std::isnan(T) ? "" : std::to_string(T)) + "," + std::to_string(v) +
                 "," + std::to_string(e + gauss(rng)) + "," + std::to_string(noise) + "," + std::to_string(p.E_star_GPa) + "\n";
        }
  }
  return csv;
}

inline cor::fitting::CoefficientTable unclamped_thesis() {
  auto t = cor::fitting::CoefficientTable::thesis_default();
  t.e_min = 0, t.e_max = 1;
  for (auto& b : t.bands) b.fitted_v_mps.reset();
  for (auto& f : t.temperature) f.fitted_T_K.reset();
  return t;
}

// The thesis table (unclamped) with band 2's shape and C2* changed so that its law at E* is
// e0 = (1 - C2*) / (1 + (v/C3)^C4) + C2*: a law unlike the thesis's band 2 for a pair "new" to it.
inline cor::fitting::CoefficientTable band2_truth(double E_star_GPa, double C2_star, double C3, double C4) {
  cor::fitting::CoefficientTable t = unclamped_thesis();
  cor::fitting::Band& b = t.bands[1];
  b.C[2] = C3, b.C[3] = C4;
  const double D = std::pow(b.c(8), b.c(9)) + b.c(10);  // C7 gives C2*(E*) with C5, C6, C8..C10 as they are
  b.C[6] = C2_star * D - b.c(5) * std::log(b.c(6) * E_star_GPa);
  return t;
}

}  // namespace fit_test

#include "cor/fitting/law.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"

namespace cor::fitting {

namespace {

// Warnings a strict law refuses; clamping is part of the model, not a use outside the data.
constexpr std::uint32_t kRefusedInStrictMode = kEStarOutsideBands | kSpeedOutsideFittedRange |
                                               kTemperatureOutsideFittedRange | kNearMeltingPoint |
                                               kNoTemperatureFactor;

double clamp_e(double e, double e_min, double e_max, Evaluation& out) {
  if (e < e_min) {
    out.warnings |= kClampedLow;
    return e_min;
  }
  if (e > e_max) {
    out.warnings |= kClampedHigh;
    return e_max;
  }
  return e;
}

}  // namespace

std::vector<std::string> describe_warnings(std::uint32_t warnings) {
  static constexpr std::pair<Warning, const char*> kTexts[] = {
      {kEStarOutsideBands, "E* outside every band of the table: the nearest band was used"},
      {kSpeedOutsideFittedRange, "impact speed outside the speeds the band was fitted on"},
      {kTemperatureOutsideFittedRange, "temperature outside the temperatures the factor was fitted on"},
      {kNearMeltingPoint, "temperature near the melting point: the correlation is not valid there"},
      {kNoTemperatureFactor, "no temperature factor for the material: room-temperature e0 used"},
      {kClampedLow, "e clamped to e_min"},
      {kClampedHigh, "e clamped to e_max"},
  };
  std::vector<std::string> out;
  for (const auto& [bit, text] : kTexts)
    if (warnings & bit) out.emplace_back(text);
  return out;
}

RestitutionLaw::RestitutionLaw(CoefficientTable table, LawOptions options)
    : table_(std::move(table)), options_(options) {
  table_.validate("coefficient table");
  if (!(options_.near_melt_fraction > 0)) throw Error("near_melt_fraction must be > 0");
}

double RestitutionLaw::temperature_part(double T_K, const std::string& material, Evaluation& out) const {
  const TemperatureFactor* f = table_.temperature_factor(material);
  if (!f) {
    out.warnings |= kNoTemperatureFactor;
    return 1.0;
  }
  if (f->fitted_T_K && !f->fitted_T_K->contains(T_K)) out.warnings |= kTemperatureOutsideFittedRange;
  if (T_K >= options_.near_melt_fraction * f->T_melt_K) out.warnings |= kNearMeltingPoint;
  return f->factor(T_K);
}

Evaluation RestitutionLaw::evaluate(double v, double E_star, std::optional<double> T,
                                    const std::string& temperature_material) const {
  return evaluate(v, E_star, T, temperature_material, nullptr);
}

Evaluation RestitutionLaw::evaluate(double v, double E_star, std::optional<double> T, const std::string& temperature_material,
                                    const PairLaw* pair) const {
  if (!std::isfinite(v) || v < 0) throw Error("impact speed must be a finite number >= 0, got " + format_double(v));
  if (!std::isfinite(E_star) || E_star <= 0) throw Error("E* must be a finite number > 0 GPa, got " + format_double(E_star));
  if (T && (!std::isfinite(*T) || *T <= 0)) throw Error("temperature must be a finite number > 0 K, got " + format_double(*T));
  Evaluation out;
  bool outside = false;
  out.band_index = table_.nearest_band(E_star, outside);
  const Band& band = table_.bands[static_cast<size_t>(out.band_index)];
  if (pair && pair->own) {
    if (pair->fitted_v_mps && !pair->fitted_v_mps->contains(v)) out.warnings |= kSpeedOutsideFittedRange;
    out.e0 = pair->e0(v);
  } else {
    if (outside) out.warnings |= kEStarOutsideBands;
    if (band.fitted_v_mps && !band.fitted_v_mps->contains(v)) out.warnings |= kSpeedOutsideFittedRange;
    out.e0 = band.e0(v, E_star);
  }
  if (T) out.temperature_factor = temperature_part(*T, temperature_material, out);
  out.e = clamp_e(out.e0 * out.temperature_factor, table_.e_min, table_.e_max, out);
  if (options_.strict && (out.warnings & kRefusedInStrictMode)) refuse_if_strict(out, v, E_star, T);
  return out;
}

void RestitutionLaw::refuse_if_strict(const Evaluation& ev, double v, double E_star, std::optional<double> T) const {
  std::string reasons;
  for (const auto& text : describe_warnings(ev.warnings & kRefusedInStrictMode))
    reasons += (reasons.empty() ? "" : "; ") + text;
  throw Error("strict mode refuses e(v=" + format_sig(v) + " m/s, E*=" + format_sig(E_star) + " GPa" +
              (T ? ", T=" + format_sig(*T) + " K" : std::string()) + "): " + reasons);
}

double thornton_yield_velocity(double sigma_Y, double R, double E_star, double m) {
  return 3.194 * std::sqrt(std::pow(sigma_Y, 5) * std::pow(R, 3) / (std::pow(E_star, 4) * m));
}

double thornton_cor(double v, double v_Y) {
  if (v <= v_Y) return 1.0;
  const double r = v_Y / v;
  const double elastic_plastic = std::sqrt(6.0 * std::sqrt(3.0) / 5.0) * std::sqrt(1.0 - r * r / 6.0);
  return elastic_plastic * std::pow(r / (r + 2.0 * std::sqrt(6.0 / 5.0 - r * r / 5.0)), 0.25);
}

ThorntonPair thornton_sphere_on_plate(const Material& particle, const Material& plate, double diameter_m) {
  const double R = diameter_m / 2.0;
  const double mass = particle.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * R * R * R;
  return {std::min(particle.yield_strength_MPa, plate.yield_strength_MPa) * 1e6, R,
          effective_modulus_GPa(particle, plate) * 1e9, mass};
}

}  // namespace cor::fitting

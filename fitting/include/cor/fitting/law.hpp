#pragma once
// The dynamic restitution law e(v, E*, T) of the thesis (Eqs. 64, 65, 67) over a coefficient table, and
// Thornton's (1997) elastic-perfectly-plastic model (Eqs. 62-63 as corrected in SPEC section 4).
// This is the one implementation every other module calls; evaluate() is cheap and does not allocate,
// so a DEM may call it at every new contact.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cor/fitting/materials.hpp"
#include "cor/fitting/table.hpp"

namespace cor::fitting {

struct LawOptions {
  // Refuse (throw cor::Error) instead of warning when the law is used outside its data: E* outside
  // every band, v outside the band's fitted speeds, T outside the factor's fitted temperatures or near
  // T_melt, or a temperature given for a material without a factor. Clamping is never refused.
  bool strict = false;
  // T / T_melt above this is "near the melting point" (the thesis's polypropylene at 150 C, 0.98 of
  // T_melt, is where its correlation failed).
  double near_melt_fraction = 0.95;
};

// Why an evaluation deserves a second look; a bitmask so that the no-warning path allocates nothing.
enum Warning : std::uint32_t {
  kNone = 0,
  kEStarOutsideBands = 1u << 0,       // nearest band used
  kSpeedOutsideFittedRange = 1u << 1,
  kTemperatureOutsideFittedRange = 1u << 2,
  kNearMeltingPoint = 1u << 3,
  kNoTemperatureFactor = 1u << 4,     // T given but the material has no A1/A2: e0 returned
  kClampedLow = 1u << 5,              // e raised to e_min
  kClampedHigh = 1u << 6,             // e lowered to e_max (normal at low speed, where e0 -> C1 = 1)
};

struct Evaluation {
  double e = 0;
  int band_index = -1;          // 0-based index into table().bands
  double e0 = 0;                // room-temperature value before the factor and the clamp
  double temperature_factor = 1;
  std::uint32_t warnings = kNone;  // Warning bits
  bool has(Warning w) const { return (warnings & w) != 0; }
};

// Human-readable text of the warning bits (allocates; for reports, not for the contact loop).
std::vector<std::string> describe_warnings(std::uint32_t warnings);

class RestitutionLaw {
 public:
  explicit RestitutionLaw(CoefficientTable table, LawOptions options = {});

  // v_impact_mps >= 0 (the normal impact speed), E* in GPa, T in K. temperature_material names the
  // material whose A1/A2 apply (see CoefficientTable::temperature_material_for for the pair rule);
  // without a temperature the room-temperature law e0 is used. Throws cor::Error for NaN or negative
  // input, an unknown temperature material with a temperature, and in strict mode for any warning
  // other than clamping.
  Evaluation evaluate(double v_impact_mps, double E_star_GPa, std::optional<double> temperature_K = std::nullopt,
                      const std::string& temperature_material = "") const;
  double e(double v_impact_mps, double E_star_GPa, std::optional<double> temperature_K = std::nullopt,
           const std::string& temperature_material = "") const {
    return evaluate(v_impact_mps, E_star_GPa, temperature_K, temperature_material).e;
  }
  // For a pair with its own law in the table (`pair` from table().pair(a, b) with own = true): that law's
  // e0 and fitted speeds instead of the band's (band_index still names the band E* falls in, and E*
  // outside every band is then no warning). pair == nullptr or own == false: the band law, as above.
  Evaluation evaluate(double v_impact_mps, double E_star_GPa, std::optional<double> temperature_K,
                      const std::string& temperature_material, const PairLaw* pair) const;
  // The same by material names (the pair's entry looked up, E* given).
  Evaluation evaluate_pair(double v_impact_mps, const std::string& material_a, const std::string& material_b,
                           double E_star_GPa, std::optional<double> temperature_K = std::nullopt,
                           const std::string& temperature_material = "") const {
    return evaluate(v_impact_mps, E_star_GPa, temperature_K, temperature_material, table_.pair(material_a, material_b));
  }

  const CoefficientTable& table() const { return table_; }
  const LawOptions& options() const { return options_; }

 private:
  double temperature_part(double T_K, const std::string& material, Evaluation& out) const;
  void refuse_if_strict(const Evaluation& ev, double v, double E_star, std::optional<double> T) const;

  CoefficientTable table_;
  LawOptions options_;
};

// Thornton (1997), Eq. 63 corrected: v_Y = 3.194 sqrt(sigma_Y^5 R*^3 / (E*^4 m*)), SI units.
double thornton_yield_velocity(double yield_strength_Pa, double R_eff_m, double E_star_Pa, double m_eff_kg);
// Thornton (1997), Eq. 62: e = 1 for v <= v_Y, else the elastic-perfectly-plastic restitution.
double thornton_cor(double v_impact_mps, double v_yield_mps);

// Thornton's inputs for a sphere of `particle` (diameter d) on a massive plate of `plate`
// (R* = R, m* = m); sigma_Y is the softer material's (the lower yield strength).
struct ThorntonPair {
  double yield_strength_Pa, R_eff_m, E_star_Pa, m_eff_kg;
  double v_yield_mps() const { return thornton_yield_velocity(yield_strength_Pa, R_eff_m, E_star_Pa, m_eff_kg); }
};
ThorntonPair thornton_sphere_on_plate(const Material& particle, const Material& plate, double diameter_m);

}  // namespace cor::fitting

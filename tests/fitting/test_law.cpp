// The law against values worked by hand from Eqs. 61-67 and Thornton's Eqs. 62-63 (SPEC section 4).
// Each expected number below is written out step by step so that it can be checked on paper; the
// tolerances are rounding of those hand steps (5-6 significant digits), not slack for the code.
#include <gtest/gtest.h>

#include <cmath>

#include "cor/common/error.hpp"
#include "cor/fitting/law.hpp"

using namespace cor::fitting;

namespace {

// glass (73 GPa, nu 0.27) on steel (200 GPa, nu 0.25), Table 6.1's row:
//   1/E* = (1 - 0.0729)/73 + (1 - 0.0625)/200 = 0.01270000 + 0.00468750 = 0.01738750 -> E* = 57.5126 GPa
// (Table 6.1 prints 57.64).
constexpr double kGlassSteelEStar = 57.5126;

}  // namespace

TEST(EffectiveModulus, Eq61ByHand) {
  EXPECT_NEAR(effective_modulus_GPa(73, 0.27, 200, 0.25), kGlassSteelEStar, 1e-4);
  // polypropylene/acrylic: 0.8236/1.3 + 0.8631/4.41 = 0.633538 + 0.195714 = 0.829252 -> 1.20591
  EXPECT_NEAR(effective_modulus_GPa(1.3, 0.42, 4.41, 0.37), 1.20591, 1e-5);
  // Table 6.1's misprinted row: tungsten carbide (622, 0.18) on stainless (200, 0.3):
  //   0.9676/622 + 0.91/200 = 0.00155563 + 0.00455 = 0.00610563 -> 163.783, not the printed 255.16.
  EXPECT_NEAR(effective_modulus_GPa(622, 0.18, 200, 0.3), 163.783, 1e-3);
  // Symmetric in the two materials.
  EXPECT_DOUBLE_EQ(effective_modulus_GPa(73, 0.27, 200, 0.25), effective_modulus_GPa(200, 0.25, 73, 0.27));
}

TEST(Law, Eq65And64ByHandBand2) {
  const CoefficientTable table = CoefficientTable::thesis_default();
  const Band& band = table.bands[1];  // 21.07 < E* <= 60.51
  // C2* = (0.001 ln(0.673 * 57.5126) + 0.841) / (0.451^0.354 + 0.458)
  //     = (0.001 * 3.65594 + 0.841) / (0.754358 + 0.458) = 0.844656 / 1.212358 = 0.696704
  EXPECT_NEAR(band.C2_star(kGlassSteelEStar), 0.696704, 2e-6);
  // e0(1.4) = (1 - 0.696704) / (1 + (1.4/2.43)^2.111) + 0.696704 = 0.303296 / 1.312200 + 0.696704 = 0.927836
  EXPECT_NEAR(band.e0(1.4, kGlassSteelEStar), 0.927836, 2e-6);
  // e0(3.0) = 0.303296 / (1 + (3.0/2.43)^2.111) + 0.696704 = 0.303296 / 2.560063 + 0.696704 = 0.815174
  EXPECT_NEAR(band.e0(3.0, kGlassSteelEStar), 0.815169, 1e-5);
}

TEST(Law, Band3WithC9ZeroByHand) {
  const CoefficientTable table = CoefficientTable::thesis_default();
  const Band& band = table.bands[2];
  // C8^0 = 1: C2* = (0.004 ln(42.6) + 0.103) / (1 + 1.928) = (0.004 * 3.751854 + 0.103) / 2.928 = 0.0403031
  EXPECT_NEAR(band.C2_star(100.0), 0.0403031, 1e-6);
  // e0(2.5) = 0.9596969 / (1 + (2.5/14.324)^0.347) + 0.0403031 = 0.9596969 / 1.545714 + 0.0403031 = 0.661196
  EXPECT_NEAR(band.e0(2.5, 100.0), 0.661196, 2e-6);
}

TEST(Law, TemperatureFactorEq67ByHand) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  // glass at 200 C = 473.15 K: -0.073 ln(473.15/1073) + 0.91 = 0.073 * 0.818866 + 0.91 = 0.969777
  const Evaluation ev = law.evaluate(3.0, kGlassSteelEStar, 473.15, "glass");
  EXPECT_NEAR(ev.temperature_factor, 0.969772, 1e-5);
  EXPECT_NEAR(ev.e, 0.969772 * 0.815169, 2e-5);
  EXPECT_EQ(ev.band_index, 1);
  EXPECT_EQ(ev.warnings, kNone);
}

TEST(Law, BandEdgesLowerExclusiveUpperInclusive) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  EXPECT_EQ(law.evaluate(2.0, 21.07).band_index, 0);
  EXPECT_EQ(law.evaluate(2.0, 21.0700001).band_index, 1);
  EXPECT_EQ(law.evaluate(2.0, 60.51).band_index, 1);
  EXPECT_EQ(law.evaluate(2.0, 255.2).band_index, 3);
}

TEST(Law, OutsideEveryBandTakesNearestWithWarningAndStrictRefuses) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  // polypropylene/acrylic, E* = 1.2059 by Eq. 61, lies just below band 1's exclusive edge 1.21.
  const Evaluation low = law.evaluate(2.0, 1.2059);
  EXPECT_EQ(low.band_index, 0);
  EXPECT_TRUE(low.has(kEStarOutsideBands));
  EXPECT_EQ(law.evaluate(2.0, 400).band_index, 3);
  const RestitutionLaw strict(CoefficientTable::thesis_default(), LawOptions{.strict = true});
  EXPECT_THROW(strict.evaluate(2.0, 1.2059), cor::Error);
  EXPECT_NO_THROW(strict.evaluate(2.0, 57.5));
}

TEST(Law, SpeedAndTemperatureRangesWarn) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  EXPECT_TRUE(law.evaluate(8.0, 57.5).has(kSpeedOutsideFittedRange));
  EXPECT_TRUE(law.evaluate(1.0, 57.5, 700.0, "glass").has(kTemperatureOutsideFittedRange));
  // polypropylene at 150 C: 423.15 / 433 = 0.977 of T_melt, within Table 3.12's range but near melting.
  const Evaluation pp = law.evaluate(2.0, 1.57, 423.15, "polypropylene");
  EXPECT_TRUE(pp.has(kNearMeltingPoint));
  EXPECT_FALSE(pp.has(kTemperatureOutsideFittedRange));
  EXPECT_TRUE(law.evaluate(2.0, 57.5, 400.0, "steel").has(kNoTemperatureFactor));
  EXPECT_DOUBLE_EQ(law.evaluate(2.0, 57.5, 400.0, "steel").e, law.evaluate(2.0, 57.5).e);
}

TEST(Law, ClampAndLowSpeedLimit) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  // v = 0: e0 = C1 = 1, clamped to the default e_max.
  const Evaluation rest = law.evaluate(0.0, 57.5);
  EXPECT_DOUBLE_EQ(rest.e0, 1.0);
  EXPECT_DOUBLE_EQ(rest.e, kDefaultEMax);
  EXPECT_TRUE(rest.has(kClampedHigh));
  CoefficientTable wide = CoefficientTable::thesis_default();
  wide.e_min = 0.7;
  EXPECT_DOUBLE_EQ(RestitutionLaw(wide).e(5.0, 100.0), 0.7);  // band 3 at 5 m/s is ~0.56
}

TEST(Law, BadArgumentsThrow) {
  const RestitutionLaw law(CoefficientTable::thesis_default());
  EXPECT_THROW(law.e(std::nan(""), 57.5), cor::Error);
  EXPECT_THROW(law.e(-1.0, 57.5), cor::Error);
  EXPECT_THROW(law.e(1.0, 0.0), cor::Error);
  EXPECT_THROW(law.e(1.0, 57.5, -3.0, "glass"), cor::Error);
}

TEST(Law, TemperatureMaterialRule) {
  const CoefficientTable t = CoefficientTable::thesis_default();
  EXPECT_EQ(t.temperature_material_for("glass", "steel"), "glass");
  EXPECT_EQ(t.temperature_material_for("steel", "polypropylene"), "polypropylene");
  EXPECT_EQ(t.temperature_material_for("glass", "polypropylene"), "polypropylene");  // lower T_melt
  EXPECT_EQ(t.temperature_material_for("steel", "acrylic"), "");
}

TEST(Thornton, YieldVelocityEq63ByHand) {
  // sigma_Y = 250 MPa, R = 1.5 mm, E* = 57.5126 GPa, m = 2500 kg/m^3 * 4/3 pi (1.5 mm)^3 = 3.53429e-5 kg:
  //   sigma^5 = 9.53674e41, R^3 = 3.375e-9, E*^4 = 1.09410e43
  //   v_Y = 3.194 sqrt(9.53674e41 * 3.375e-9 / (1.09410e43 * 3.53429e-5)) = 3.194 * 0.00291952 = 0.0093249
  EXPECT_NEAR(thornton_yield_velocity(250e6, 1.5e-3, kGlassSteelEStar * 1e9, 3.53429e-5), 0.0093249, 2e-7);
}

TEST(Thornton, CorEq62ByHand) {
  // v_Y/v = 0.1: sqrt(6 sqrt(3)/5) = 1.441714; sqrt(1 - 0.01/6) = 0.999166;
  //   (0.1 / (0.1 + 2 sqrt(1.2 - 0.002)))^(1/4) = (0.1 / 2.289317)^(1/4) = 0.457171
  //   e = 1.441714 * 0.999166 * 0.457171 = 0.658558
  EXPECT_NEAR(thornton_cor(1.0, 0.1), 0.658558, 2e-6);
  EXPECT_DOUBLE_EQ(thornton_cor(0.05, 0.1), 1.0);  // no plastic yield below v_Y
  // Continuous at v = v_Y: 1.441714 * sqrt(5/6) * (1/3)^(1/4) = 1.441714 * 0.912871 * 0.759836 = 1.00000
  EXPECT_NEAR(thornton_cor(0.1 * (1 + 1e-12), 0.1), 1.0, 1e-9);
  // Far above v_Y, e ~ v^(-1/4): doubling v divides e by 2^(1/4) to within O((v_Y/v)) terms.
  EXPECT_NEAR(thornton_cor(2000.0, 1.0) / thornton_cor(1000.0, 1.0), std::pow(2.0, -0.25), 1e-3);
}

TEST(Thornton, SphereOnPlateUsesSofterYieldAndSphereMass) {
  const MaterialDatabase db = MaterialDatabase::bundled();
  const ThorntonPair p = thornton_sphere_on_plate(db.get("glass"), db.get("steel"), 3e-3);
  EXPECT_DOUBLE_EQ(p.yield_strength_Pa, 250e6);  // steel's 250 MPa is below glass's
  EXPECT_NEAR(p.m_eff_kg, 3.53429e-5, 1e-9);     // 2500 kg/m^3 sphere of 3 mm
  EXPECT_DOUBLE_EQ(p.R_eff_m, 1.5e-3);
}

TEST(Materials, BundledCoversTable61AndDropCases) {
  const MaterialDatabase db = MaterialDatabase::bundled();
  for (const char* name : {"polypropylene", "acrylic", "glass", "steel", "s7_steel", "aluminium_oxide",
                           "aluminium_alloy", "chrome_steel", "aluminium_bronze", "brass", "stainless_steel",
                           "low_carbon_steel", "tungsten_carbide"}) {
    ASSERT_TRUE(db.contains(name)) << name;
    EXPECT_FALSE(db.get(name).source.empty()) << name;
  }
  EXPECT_NEAR(effective_modulus_GPa(db.get("polypropylene"), db.get("steel")), 1.56684, 1e-5);
}

TEST(Materials, UnknownNameListsKnownOnes) {
  const MaterialDatabase db = MaterialDatabase::bundled();
  try {
    db.get("unobtainium");
    FAIL();
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown material 'unobtainium' (known: acrylic"), std::string::npos);
  }
}

TEST(Materials, MergeOverridesAndBadRowsNameTheLine) {
  MaterialDatabase db = MaterialDatabase::bundled();
  db.merge(MaterialDatabase::parse("name,E_GPa,poisson,density_kg_m3,yield_strength_MPa,T_melt_K\n"
                                   "glass,70,0.22,2450,900,980\nrubber,0.01,0.49,1100,10,450\n",
                                   "mine.csv"));
  EXPECT_DOUBLE_EQ(db.get("glass").E_GPa, 70);
  EXPECT_TRUE(db.contains("rubber"));
  EXPECT_THROW(MaterialDatabase::parse("name,E_GPa,poisson,density_kg_m3,yield_strength_MPa,T_melt_K\n"
                                       "x,70,0.6,2450,900,980\n", "bad.csv"),
               cor::Error);
  EXPECT_THROW(MaterialDatabase::parse("name,E_GPa\nx,70\n", "short.csv"), cor::Error);
}

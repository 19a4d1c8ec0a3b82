// Refits that change only what was measured (issue 14): a new pair in a band whose prior law serves other
// pairs gets its own law and leaves theirs unchanged; a band refit on request reports how far it moves them.
#include <gtest/gtest.h>

#include <cmath>

#include "cor/fitting/fit.hpp"
#include "fit_test_data.hpp"

using namespace cor::fitting;

namespace {

// The new pair's true law: a band-2 logistic unlike the thesis's band 2 (C2* 0.55 at its E*, C3 1.5, C4 2),
// so that a band refit on this pair alone would visibly move the thesis pairs of band 2.
constexpr double kNewEStar = 32.07;  // an Al 7075 bead on granite by Eq. 61
CoefficientTable new_pair_truth() { return fit_test::band2_truth(kNewEStar, 0.55, 1.5, 2.0); }

// The largest |e| change of a prior pair between two tables over its speeds (room temperature).
double max_change(const CoefficientTable& before, const CoefficientTable& after, const PairLaw& p) {
  CoefficientTable a = before, b = after;
  a.e_min = b.e_min = 0, a.e_max = b.e_max = 1;  // unclamped: the law itself
  const RestitutionLaw la(a), lb(b);
  double worst = 0;
  for (int i = 0; i <= 64; ++i) {
    const double v = p.fitted_v_mps->lo + (p.fitted_v_mps->hi - p.fitted_v_mps->lo) * i / 64;
    worst = std::max(worst, std::abs(lb.evaluate_pair(v, p.particle, p.plate, p.E_star_GPa).e -
                                     la.evaluate_pair(v, p.particle, p.plate, p.E_star_GPa).e));
  }
  return worst;
}

struct NewPair : ::testing::Test {
  RestitutionLaw truth{new_pair_truth()};
  MaterialDatabase db = MaterialDatabase::bundled();
  // 8 speeds x 3 drops over 0.8-3.5 m/s, noise 0.01: 24 bounces, as in the example.
  Dataset data = parse_dataset(fit_test::draw_dataset({{"al7075", "granite", kNewEStar, 0.8, 3.5, {}}}, truth, 0.01, 8, 3, 21),
                               "al.csv", db);
  CoefficientTable prior = CoefficientTable::thesis_default();
  FitResult fit(bool refit_bands) {
    FitOptions o;
    o.bootstrap = 50;
    o.refit_bands = refit_bands;
    return fit_dataset(data, prior, db, o);
  }
};

}  // namespace

TEST_F(NewPair, HeldOutPriorPairsDoNotMoveAndTheNewPairGetsItsOwnLaw) {
  const FitResult r = fit(false);
  ASSERT_EQ(prior.pairs.size(), 14u);  // Table 6.1's pairs, each with the speeds behind it
  // The acceptance bound: the law at the prior's pairs moves by no more than 0.002.
  for (const auto& p : prior.pairs) EXPECT_LE(max_change(prior, r.table, p), 0.002) << p.particle << "/" << p.plate;
  EXPECT_NE(r.bands[1].status.find("kept from the prior"), std::string::npos);
  for (const auto& w : r.warnings) EXPECT_EQ(w.find("moves"), std::string::npos) << w;
  // The new pair's own law follows its truth within the noise over its speeds (24 points of sd 0.01, four
  // parameters: the curve's own error is ~0.005).
  const PairLaw* own = r.table.pair("granite", "al7075");  // either order
  ASSERT_NE(own, nullptr);
  ASSERT_TRUE(own->own);
  const RestitutionLaw fitted(r.table);
  for (double v = 0.8; v <= 3.5; v += 0.1)
    EXPECT_NEAR(fitted.evaluate_pair(v, "al7075", "granite", kNewEStar).e0, truth.e(v, kNewEStar), 0.01) << v;
  // The law by E* alone (no pair) is still the band's: the thesis's band 2.
  EXPECT_NEAR(fitted.evaluate(2.0, kNewEStar).e0, prior.bands[1].e0(2.0, kNewEStar), 1e-12);
  // Its replicates exist (the bootstrap of its own fit) and vary.
  ASSERT_TRUE(r.table.replicates.has_value());
  ASSERT_GT(r.table.replicate_count(), 40u);
  EXPECT_NE(r.table.replicate(0).pair("al7075", "granite")->C2_star, r.table.replicate(1).pair("al7075", "granite")->C2_star);
}

TEST_F(NewPair, ABandRefitOnRequestReportsAndWarnsHowFarItMovesThePriorPairs) {
  const FitResult r = fit(true);
  ASSERT_EQ(r.bands[1].status, "fitted");
  const PriorPairChange* glass_steel = nullptr;
  for (const auto& c : r.prior_changes)
    if (c.particle == "glass" && c.plate == "steel") glass_steel = &c;
  ASSERT_NE(glass_steel, nullptr);
  // The refit follows the new pair's law, whose e differs from the thesis band's at glass/steel by far more
  // than 0.01; the reported figure is the same max over glass/steel's speeds computed independently here.
  const PairLaw& p = *prior.pair("glass", "steel");
  EXPECT_NEAR(glass_steel->max_abs_change, max_change(prior, r.table, p), 1e-9);
  EXPECT_GT(glass_steel->max_abs_change, 0.05);
  bool warned = false;
  for (const auto& w : r.warnings) warned |= w.find("moves glass/steel's e") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST_F(NewPair, TheTableRoundTripsItsPairLawsAndANewRefitOfThatTableKeepsThemToo) {
  const FitResult r = fit(false);
  const CoefficientTable back = CoefficientTable::from_json(r.table.to_json(), "t.json");
  const PairLaw* own = back.pair("al7075", "granite");
  ASSERT_NE(own, nullptr);
  EXPECT_TRUE(own->own);
  EXPECT_EQ(own->C2_star, r.table.pair("al7075", "granite")->C2_star);
  // Refitting that table with data for one of the thesis's pairs only (glass/steel, drawn from the thesis
  // law) keeps band 2 again: the new pair's own law and the other prior pairs stay as they were.
  RestitutionLaw thesis{fit_test::unclamped_thesis()};
  const Dataset gs = parse_dataset(fit_test::draw_dataset({{"glass", "steel", 57.51, 1.4, 5.5, {}}}, thesis, 0.01, 8, 3, 5), "gs.csv", db);
  FitOptions o;
  o.bootstrap = 0;
  const FitResult again = fit_dataset(gs, back, db, o);
  EXPECT_EQ(again.table.pair("al7075", "granite")->C2_star, own->C2_star);
  for (const auto& p : prior.pairs)
    if (!p.is("glass", "steel")) {
      EXPECT_LE(max_change(back, again.table, p), 0.002) << p.particle << "/" << p.plate;
    }
}

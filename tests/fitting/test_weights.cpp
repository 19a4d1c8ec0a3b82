// Weights (issue 14): warnings when chi2/dof is far from 1 or cor_std spans orders of magnitude, the
// cor_std floor, and standard errors scaled by sqrt(chi2/dof) or not.
#include <gtest/gtest.h>

#include <cmath>

#include "cor/fitting/fit.hpp"
#include "fit_test_data.hpp"

using namespace cor::fitting;

namespace {

bool has_warning(const FitResult& r, const std::string& text) {
  for (const auto& w : r.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

// One band-1 pair, 10 speeds x 3 drops over 0.8-6 m/s, drawn with noise `noise` but labelled cor_std
// `claimed` (the tracker's case: cor_std 8x smaller than the real scatter).
Dataset drawn(double noise, double claimed, const DatasetOptions& options = {}) {
  RestitutionLaw truth{fit_test::unclamped_thesis()};
  std::string csv = fit_test::draw_dataset({{"p", "q", 3.0, 0.8, 6.0, {}}}, truth, noise, 10, 3, 7);
  // Replace the cor_std column (the 7th field) by the claimed value.
  std::string out;
  size_t start = 0;
  bool header = true;
  while (start < csv.size()) {
    const size_t end = csv.find('\n', start);
    std::string line = csv.substr(start, end - start);
    if (!header) {
      size_t comma = 0;
      for (int i = 0; i < 6; ++i) comma = line.find(',', comma) + 1;
      const size_t next = line.find(',', comma);
      line = line.substr(0, comma) + std::to_string(claimed) + line.substr(next);
    }
    out += line + "\n", header = false, start = end + 1;
  }
  return parse_dataset(out, "w.csv", MaterialDatabase::bundled(), options);
}

FitResult fit_of(const Dataset& d, bool scale = true) {
  FitOptions o;
  o.bootstrap = 0;
  o.refit_bands = true;
  o.scale_standard_errors = scale;
  return fit_dataset(d, fit_test::unclamped_thesis(), MaterialDatabase::bundled(), o);
}

}  // namespace

TEST(Weights, ChiSquarePerDofFarFromOneWarnsAndHonestWeightsDoNot) {
  // Real scatter 0.01 labelled 0.00125: chi2/dof about (0.01/0.00125)^2 = 64. (At 0.01 the true e stays
  // four noise sd below 1 over these speeds, so no drawn row exceeds 1 and is dropped.)
  const FitResult bad = fit_of(drawn(0.01, 0.00125));
  EXPECT_GT(bad.bands[0].fit.chi2_per_dof, 30);
  EXPECT_TRUE(has_warning(bad, "band 1: chi2/dof"));
  // cor_std equal to the noise: chi2/dof ~ 1 +- sqrt(2/26) = 0.28 (30 rows, 4 free), no warning.
  const FitResult good = fit_of(drawn(0.01, 0.01));
  EXPECT_NEAR(good.bands[0].fit.chi2_per_dof, 1.0, 3 * 0.28) << good.bands[0].fit.rmse << " n " << good.bands[0].fit.n << " " << good.bands[0].status;
  EXPECT_FALSE(has_warning(good, "chi2/dof"));
}

TEST(Weights, StandardErrorsScaleBySqrtChiSquarePerDofOnlyWhenAsked) {
  const Dataset d = drawn(0.01, 0.00125);
  const FitResult scaled = fit_of(d, true), absolute = fit_of(d, false);
  auto se = [](const FitResult& r, const char* name) -> double {
    for (const auto& e : r.bands[0].coefficients)
      if (e.name == name) return e.standard_error;
    return NAN;
  };
  // Same fit, the covariance times chi2/dof: the ratio of the errors is sqrt(chi2/dof) (dof = n - free).
  const double chi2_dof = scaled.bands[0].fit.chi2_per_dof;
  for (const char* name : {"C3", "C4", "C7"}) EXPECT_NEAR(se(scaled, name) / se(absolute, name), std::sqrt(chi2_dof), 0.02 * std::sqrt(chi2_dof)) << name;
}

TEST(Weights, WeightsSpanningOrdersOfMagnitudeWarnAndTheFloorRaisesCorStd) {
  Dataset d = drawn(0.01, 0.01);
  d.rows[0].cor_std = 1e-5;  // one row claims a thousand times the precision of the others
  EXPECT_TRUE(has_warning(fit_of(d), "cor_std spans"));
  // --cor-std-floor 0.005: every cor_std below it is raised to it, counted.
  DatasetOptions floor;
  floor.cor_std_floor = 0.005;
  const Dataset floored = drawn(0.01, 0.001, floor);
  EXPECT_EQ(floored.cor_std_floored, floored.rows.size());
  for (const auto& o : floored.rows) EXPECT_EQ(o.cor_std, 0.005);
}

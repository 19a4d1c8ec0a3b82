// The drag laws against their limits and against the formula as written (BVK), and the registry.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "cor/cfd/drag.hpp"
#include "cor/common/error.hpp"

namespace {

using namespace cor::cfd;

constexpr double kMu = 1.8e-5, kRho = 1.184, kD = 4.04e-3;

DragInput input(double eps, double slip) { return {eps, slip, kD, kRho, kMu}; }

// The formula exactly as MFIX writes it (and the issue quotes it); defined for Re > 0 only.
double bvk_as_written(double eps, double re) {
  const double phi = 1 - eps;
  return 10 * phi / (eps * eps) + eps * eps * (1 + 1.5 * std::sqrt(phi)) +
         0.413 * re / (24 * eps * eps) * (1 / eps + 3 * eps * phi + 8.4 * std::pow(re, -0.343)) /
             (1 + std::pow(10.0, 3 * phi) * std::pow(re, -(0.5 + 2 * phi)));
}

TEST(Drag, BvkMatchesTheFormulaAsWritten) {
  for (double eps : {0.36, 0.45, 0.6, 0.8, 0.95, 1.0})
    for (double re : {1e-3, 0.1, 1.0, 10.0, 100.0, 1000.0, 1e4})
      EXPECT_NEAR(BvkDrag::dimensionless_force(eps, re), bvk_as_written(eps, re),
                  1e-12 * bvk_as_written(eps, re))
          << "eps " << eps << " Re " << re;
}

// An isolated sphere at vanishing Re feels Stokes drag 3 pi mu d w, i.e. K = 18 mu / d^2 per unit volume.
// At Re = 1e-6 the inertial corrections are below 1e-6 relative (Wen-Yu: 0.15 Re^0.687 ~ 1e-5; we allow 2e-5).
TEST(Drag, EveryLawGivesStokesDragForAnIsolatedSphere) {
  const double slip = 1e-6 * kMu / (kRho * kD);  // Re = 1e-6
  const double stokes = 18 * kMu / (kD * kD);
  for (const std::string& name : drag_model_names()) {
    const auto law = make_drag_model(name);
    EXPECT_NEAR(law->coefficient(input(1.0, slip)), stokes, 2e-5 * stokes) << name;
    EXPECT_TRUE(std::isfinite(law->coefficient(input(1.0, 0.0)))) << name << " at zero slip";
  }
}

// Beetstra et al. built their low-Re term to reproduce Carman-Kozeny (180 phi^2 mu U / (eps^3 d^2)) in
// dense beds; the eps^2 (1 + 1.5 sqrt(phi)) term adds 1% at eps = 0.4 and 2.6% at eps = 0.5.
TEST(Drag, BvkAtLowReynoldsIsCarmanKozenyInDenseBeds) {
  for (double eps : {0.36, 0.4, 0.45, 0.5}) {
    const double phi = 1 - eps, superficial = 1e-4;
    const double bvk_gradient = phi * BvkDrag{}.coefficient(input(eps, superficial / eps)) * superficial / (eps * eps);
    const double carman = 180 * phi * phi * kMu * superficial / (eps * eps * eps * kD * kD);
    EXPECT_NEAR(bvk_gradient / carman, 1.0, 0.03) << "eps " << eps;
  }
}

// Gidaspow is Ergun below eps = 0.8: phi K U / eps^2 = 150 phi^2 mu U/(eps^3 d^2) + 1.75 phi rho U^2/(eps^3 d).
TEST(Drag, GidaspowIsErgunInDenseBedsAndWenYuInDiluteOnes) {
  const double eps = 0.45, phi = 1 - eps, u = 0.5;
  const double ergun = 150 * phi * phi * kMu * u / std::pow(eps, 3) / (kD * kD) + 1.75 * phi * kRho * u * u / (std::pow(eps, 3) * kD);
  EXPECT_NEAR(phi * GidaspowDrag{}.coefficient(input(eps, u / eps)) * u / (eps * eps), ergun, 1e-12 * ergun);
  EXPECT_DOUBLE_EQ(GidaspowDrag{}.coefficient(input(0.9, 3.0)), WenYuDrag{}.coefficient(input(0.9, 3.0)));
}

// Wen-Yu's Schiller-Naumann Cd, 24/Re (1 + 0.15 Re^0.687) = 0.438 at Re = 1000, meets the Newton value 0.44
// there to within 1%: the switch must not jump further.
TEST(Drag, WenYuIsNearlyContinuousAtReynolds1000) {
  const double slip_at_1000 = 1000 * kMu / (kRho * kD);
  const double below = WenYuDrag{}.coefficient(input(1.0, slip_at_1000 * (1 - 1e-9)));
  const double above = WenYuDrag{}.coefficient(input(1.0, slip_at_1000 * (1 + 1e-9)));
  EXPECT_NEAR(below / above, 1.0, 0.01);
}

TEST(Drag, RegistryNamesEveryLawAndRejectsUnknownOnes) {
  for (const std::string& name : drag_model_names()) EXPECT_EQ(make_drag_model(name)->name(), name);
  try {
    make_drag_model("stokes");
    FAIL() << "no error for an unknown drag model";
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("bvk, wen-yu, gidaspow"), std::string::npos) << e.what();
  }
}

}  // namespace

// The gas solver alone: ideal-gas density, developed plane Poiseuille flow (viscous terms and the
// pressure gradient), mass conservation with a spout and a varying void fraction, and bad input; each
// with the explicit and the implicit predictor, and the implicit predictor's steady state and transient
// against the explicit one's.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "cor/cfd/solver.hpp"
#include "cor/common/error.hpp"

namespace {

using namespace cor::cfd;

// Air at 25 C and 1 atm: 1.184 kg/m^3 (CRC Handbook), from p M / (R T).
TEST(Gas, IdealGasDensityOfAirAtRoomTemperature) {
  EXPECT_NEAR(GasProperties{}.density_kg_m3(), 1.184, 0.001);
  GasProperties hot;
  hot.temperature_K = 596;
  EXPECT_NEAR(hot.density_kg_m3(), 0.5 * GasProperties{}.density_kg_m3(), 1e-12);
}

// Plug flow enters between two no-slip plates (x), free-slip in y, and develops into the parabola
// w(x) = 6 U x (h - x) / h^2 with dp/dz = -12 mu U / h^2. Re = U h / nu = 0.5, so the entrance length is
// ~0.6 h; we look at 3 h downstream. The MAC ghost-cell wall is second order: (dx/h)^2 = 0.4% at 16
// cells, so 1% on the profile and on the gradient.
std::string predictor_name(const testing::TestParamInfo<Convection>& info) {
  return info.param == Convection::implicit_upwind ? "Implicit" : "Explicit";
}

struct Channel {
  double h = 0.01, length = 0.04, mean = 0;
  GasProperties gas;
  Grid grid;
  SolverSettings settings;
  Boundaries bc;
  // Plates in x, free slip in y; the inflow's Reynolds number U h / nu.
  Channel(double reynolds, Convection convection, double max_courant)
      : grid(GridSpec{Index3{16, 1, 32}, Vec3{0, 0, 0}, Vec3{h, h / 16, length}}) {
    gas.viscosity_Pa_s = 1e-3;
    mean = reynolds * gas.viscosity_Pa_s / gas.density_kg_m3() / h;
    bc.background_velocity_m_s = mean;
    bc.y_walls = SideWall::free_slip;
    settings.gravity = {0, 0, 0};
    settings.convection = convection;
    settings.max_courant = max_courant;
    settings.momentum_tolerance = 1e-10;
  }
  double viscous_time() const { return h * h * gas.density_kg_m3() / gas.viscosity_Pa_s; }
};

// With a fixed step dt, or 0.9 of the solver's limit at each step.
GasSolver run_channel(const Channel& c, double duration, double fixed_dt = 0) {
  GasSolver solver(c.grid, c.gas, c.bc, c.settings);
  while (solver.time() < duration * (1 - 1e-9)) solver.step(fixed_dt > 0 ? fixed_dt : 0.9 * solver.max_stable_dt());
  return solver;
}

// Plug flow enters between two no-slip plates (x), free-slip in y, and develops into the parabola
// w(x) = 6 U x (h - x) / h^2 with dp/dz = -12 mu U / h^2. Re = U h / nu = 0.5, so the entrance length is
// ~0.6 h; we look at 3 h downstream. The MAC ghost-cell wall is second order: (dx/h)^2 = 0.4% at 16
// cells, so 1% on the profile and on the gradient. The implicit predictor runs at 20 times the explicit
// viscous limit and must reach the same steady state.
class ChannelFlow : public testing::TestWithParam<Convection> {};

TEST_P(ChannelFlow, DevelopedChannelFlowIsPoiseuille) {
  const Channel c(0.5, GetParam(), GetParam() == Convection::implicit_upwind ? 20 : 0.5);
  GasSolver probe(c.grid, c.gas, c.bc);  // the explicit limit, for the implicit run's fixed step
  const double dt = GetParam() == Convection::implicit_upwind ? 20 * probe.max_stable_dt() : 0.0;
  const GasSolver solver = run_channel(c, 1.5 * c.viscous_time(), dt);  // converged to < 1e-4
  const Grid& grid = c.grid;
  const double h = c.h, mean = c.mean;
  const int k = 3 * 32 / 4;  // 3 h downstream
  double worst = 0;
  for (int i = 0; i < 16; ++i) {
    const double x = grid.cell_centre(0, i);
    const double exact = 6 * mean * x * (h - x) / (h * h);
    const double w = solver.velocity().component[2][grid.face(2, {i, 0, k})];
    worst = std::max(worst, std::abs(w - exact) / (1.5 * mean));
  }
  EXPECT_LT(worst, 0.01) << "largest profile error relative to the centreline velocity";
  const double dpdz = (solver.pressure()[grid.cell(8, 0, k)] - solver.pressure()[grid.cell(8, 0, k - 4)]) /
                      (4 * grid.h(2));
  const double gradient_ratio = dpdz / (-12 * c.gas.viscosity_Pa_s * mean / (h * h));
  std::printf("Poiseuille: worst profile error %.2e of centreline, dp/dz ratio - 1 = %.2e (%ld steps)\n", worst,
              gradient_ratio - 1, solver.steps());
  EXPECT_NEAR(gradient_ratio, 1.0, 0.01);
  // Sharper: second differences are exact for the parabola, and the ghost-cell wall (u_0 = -u_1) puts the
  // effective plates at R^2 = (h^2 + dx^2)/4; with the flux fixed this gives, exactly on the grid,
  // dp/dz = -12 mu U / h^2 / (1 + 2 (dx/h)^2), i.e. -0.775% at 16 cells. 1e-3 leaves the entrance and
  // time-convergence residues.
  const double dx_over_h = 1.0 / 16;
  EXPECT_NEAR(gradient_ratio * (1 + 2 * dx_over_h * dx_over_h), 1.0, 1e-3);
}

INSTANTIATE_TEST_SUITE_P(Predictors, ChannelFlow,
                         testing::Values(Convection::explicit_upwind, Convection::implicit_upwind), predictor_name);

double largest_difference(const GasSolver& a, const GasSolver& b) {
  double worst = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (size_t id = 0; id < a.velocity().component[axis].size(); ++id)
      worst = std::max(worst, std::abs(a.velocity().component[axis][id] - b.velocity().component[axis][id]));
  return worst;
}

// At Re = 50 the entrance region is convection-dominated (entrance length ~0.06 Re h = 3 h: the whole
// channel). Both predictors discretise the same steady equations (upwind convection with the same
// carriers, the same viscous stencil, the same momentum diagonal in the projection), so their steady
// states agree to the convergence of the runs, reached by the implicit one at Courant 10 in a twentieth of
// the steps. Measured: 5.6e-7 of U after 4 viscous times h^2/nu (the slowest mode is the channel's length,
// not its width), 2e-10 after 8.
TEST(ImplicitPredictor, SteadyStateIsTheExplicitOneAtHighReynolds) {
  const Channel explicit_case(50, Convection::explicit_upwind, 0.5), implicit_case(50, Convection::implicit_upwind, 10);
  const GasSolver a = run_channel(explicit_case, 8 * explicit_case.viscous_time());
  const GasSolver b = run_channel(implicit_case, 8 * implicit_case.viscous_time());
  const double difference = largest_difference(a, b) / explicit_case.mean;
  std::printf("Re 50 steady state: %ld explicit and %ld implicit steps, largest difference %.2e of U\n", a.steps(),
              b.steps(), difference);
  EXPECT_LT(difference, 1e-8);
  EXPECT_LT(b.steps() * 10, a.steps());
}

// The transient: backward Euler is first order in time, so at the same fixed dt (below the explicit limit)
// the two predictors differ by O(dt), and halving dt halves the difference. Start-up of the Re = 50
// channel after 0.05 viscous times (the boundary layers still growing), against a reference run at dt/16.
TEST(ImplicitPredictor, TransientConvergesAtFirstOrder) {
  const Channel c(50, Convection::implicit_upwind, 10);
  Channel reference_case = c;
  reference_case.settings.convection = Convection::explicit_upwind;
  reference_case.settings.max_courant = 1;
  GasSolver probe(c.grid, c.gas, c.bc, reference_case.settings);
  const double dt = 0.9 * probe.max_stable_dt(), duration = 64 * dt;
  const GasSolver reference = run_channel(reference_case, duration, dt / 16);
  const double coarse = largest_difference(run_channel(c, duration, dt), reference);
  const double fine = largest_difference(run_channel(c, duration, dt / 2), reference);
  std::printf("transient: error %.3e at dt, %.3e at dt/2 (ratio %.2f)\n", coarse / c.mean, fine / c.mean, coarse / fine);
  EXPECT_GT(coarse / fine, 1.7);
  EXPECT_LT(coarse / fine, 2.4);
  EXPECT_LT(coarse / c.mean, 0.05);
}

// A spout slot and a background distributor into a box whose void fraction varies in space and in time
// (a bump that moves up). Continuity d(eps)/dt + div(eps u) = 0 must hold in every cell to the pressure
// solver's tolerance: |r| <= 1e-10 |b| bounds each cell's residual by 1e-10 sqrt(cells) times the largest
// cell flux, i.e. below 1e-8 of the inflow here.
class MassConservation : public testing::TestWithParam<Convection> {};

TEST_P(MassConservation, ConservesMassWithASpoutAndAMovingVoidFraction) {
  const Grid grid({{10, 4, 20}, {0, 0, 0}, {0.05, 0.02, 0.1}});
  Boundaries bc;
  bc.background_velocity_m_s = 0.5;
  bc.patches.push_back({"spout", 0.02, 0.03, 0.0, 0.02, 5.0});
  SolverSettings settings;
  settings.convection = GetParam();
  GasSolver solver(grid, GasProperties{}, bc, settings);
  const double dt = 2e-4;
  auto bump = [&](int s) {
    std::vector<double> eps(grid.cell_count());
    for (int k = 0; k < 20; ++k)
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 10; ++i) {
          const double z = grid.cell_centre(2, k) - 0.03 - 0.2 * s * dt, x = grid.cell_centre(0, i) - 0.025;
          eps[grid.cell(i, j, k)] = 1 - 0.5 * std::exp(-(x * x + z * z) / (2 * 0.01 * 0.01));
        }
    return eps;
  };
  solver.initialise_void_fraction(bump(0));
  for (int s = 1; s <= 40; ++s) {
    const std::vector<double> eps = bump(s);
    const double gas_before = [&] { double v = 0; for (double e : solver.void_fraction()) v += e; return v; }();
    solver.set_void_fraction(eps);
    const StepReport r = solver.step(dt);
    double gas_after = 0;
    for (double e : eps) gas_after += e;
    const double storage = (gas_after - gas_before) * grid.cell_volume() / dt;
    const double expected_inflow = (0.5 * (0.05 * 0.02 - 0.01 * 0.02) + 5.0 * 0.01 * 0.02);
    ASSERT_NEAR(r.inflow_m3_s, expected_inflow, 1e-12);
    EXPECT_LT(r.max_continuity_residual_m3_s, 1e-8 * r.inflow_m3_s) << "step " << s;
    EXPECT_NEAR(r.inflow_m3_s - r.outflow_m3_s, storage, 1e-8 * r.inflow_m3_s) << "step " << s;
  }
}

INSTANTIATE_TEST_SUITE_P(Predictors, MassConservation,
                         testing::Values(Convection::explicit_upwind, Convection::implicit_upwind), predictor_name);

TEST(Gas, RejectsBadInputWithClearMessages) {
  auto expect_error = [](auto&& make, const std::string& fragment) {
    try {
      make();
      ADD_FAILURE() << "no error, expected '" << fragment << "'";
    } catch (const cor::Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error([] { Grid({{0, 4, 4}, {0, 0, 0}, {1, 1, 1}}); }, "cells along x");
  expect_error([] { Grid({{4, 4, 4}, {0, 0, 1}, {1, 1, 1}}); }, "empty along z");
  const Grid grid({{8, 4, 8}, {0, 0, 0}, {0.08, 0.04, 0.08}});
  Boundaries outside;
  outside.patches.push_back({"spout", 0.07, 0.09, 0.0, 0.04, 10.0});
  expect_error([&] { GasSolver(grid, GasProperties{}, outside); }, "outside the bottom face");
  Boundaries ok;
  ok.background_velocity_m_s = 10;
  GasSolver solver(grid, GasProperties{}, ok);
  expect_error([&] { solver.step(1e-3); }, "Courant");  // 10 m/s * 1 ms / 1 cm = 1 > 0.5
  SolverSettings strict;
  strict.pressure_max_iterations = 1;
  strict.pressure_tolerance = 1e-14;
  GasSolver starved(grid, GasProperties{}, ok, strict);
  const std::vector<double> velocity_before = starved.velocity().component[2];
  expect_error([&] { starved.step(1e-4); }, "pressure solve diverged at step 1");
  expect_error([&] { starved.step(1e-4); }, "relative residual");
  // The failed step left the state as it was (the solver's buffers are reused, the fields are not).
  EXPECT_EQ(starved.steps(), 0);
  EXPECT_EQ(starved.velocity().component[2], velocity_before);
  for (double p : starved.pressure()) EXPECT_EQ(p, 0.0);
  expect_error([&] { solver.set_void_fraction(std::vector<double>(grid.cell_count(), 0.1)); }, "outside [0.2");
}

}  // namespace

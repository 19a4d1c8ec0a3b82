// Cost of one gas step on the full spouted-bed grid of Table 3.6 (26 x 14 x 167 cells, 0.154 x 0.084 x 1.0 m):
// a packed bed region (eps 0.4 below 0.19 m) with its BVK drag coefficient for particles at rest, 2.5 m/s
// background and a 60 m/s spout through the 22 x 11 mm slot. Steps at 0.9 of the stability limit and prints
// the wall time per step, pressure iterations, the worst cell mass imbalance over the inflow and the gas
// alone's wall time per simulated second. The particles' share is measured by bench/cfd/full_bed_speed.sh.
//
// With --implicit the backward-Euler predictor at --max-courant (the full-bed case's scheme: implicit, Courant 3);
// the wall time of the predictor and of the pressure solve are printed besides the whole step's.
//
// With --reference-tolerance R a second solver steps alongside at pressure tolerance R (e.g. 1e-13) and the
// largest differences of pressure, its gradient and the velocity after the steps are printed: what a looser
// --tolerance changes in the fields the particles feel.
//
//   bench_cfd_gas_step [--steps 40] [--tolerance 1e-10] [--implicit] [--max-courant 0.5 | 3]
//                      [--reference-tolerance R]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <optional>
#include <cmath>

#include "cor/cfd/drag.hpp"
#include "cor/cfd/solver.hpp"

int main(int argc, char** argv) {
  using namespace cor::cfd;
  int steps = 40;
  double tolerance = 1e-10;
  bool implicit = false;
  double max_courant = 0, reference_tolerance = 0;
  CLI::App app("one gas step on the full spouted-bed grid");
  app.add_option("--steps", steps, "gas steps")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--tolerance", tolerance, "relative tolerance of the pressure solve")->capture_default_str();
  app.add_flag("--implicit", implicit, "the implicit (backward Euler) momentum predictor");
  app.add_option("--max-courant", max_courant, "Courant limit (default 0.5 explicit, 3 implicit)");
  app.add_option("--reference-tolerance", reference_tolerance, "step a second solver at this pressure tolerance and compare");
  CLI11_PARSE(app, argc, argv);
  try {
    const GridSpec spec{{26, 14, 167}, {0, 0, 0}, {0.154, 0.084, 1.0}};
    const Grid grid(spec);
    Boundaries b;
    b.background_velocity_m_s = 2.5;
    b.patches.push_back({"spout", 0.077 - 0.011, 0.077 + 0.011, 0.042 - 0.0055, 0.042 + 0.0055, 60.0});
    SolverSettings settings;
    settings.pressure_tolerance = tolerance;
    if (implicit) settings.convection = Convection::implicit_upwind;
    settings.max_courant = max_courant > 0 ? max_courant : (implicit ? 3.0 : 0.5);
    const GasProperties air;
    GasSolver gas(grid, air, b, settings);
    const size_t n = grid.cell_count();
    std::vector<double> eps(n, 1.0);
    const BvkDrag drag;
    MomentumExchange exchange(grid);
    constexpr double kBedTop = 0.19, kBedEps = 0.4, kDiameter = 4.04e-3;
    const double k = drag.coefficient({kBedEps, 2.5 / kBedEps, kDiameter, air.density_kg_m3(), air.viscosity_Pa_s});
    for (int kz = 0; kz < grid.n(2); ++kz)
      for (int j = 0; j < grid.n(1); ++j)
        for (int i = 0; i < grid.n(0); ++i) {
          if ((kz + 0.5) * grid.h(2) > kBedTop) continue;
          const size_t id = grid.cell({i, j, kz});
          eps[id] = kBedEps;
          exchange.beta[id] = (1 - kBedEps) * k;
        }
    gas.initialise_void_fraction(eps);
    std::optional<GasSolver> reference;
    if (reference_tolerance > 0) {
      SolverSettings r = settings;
      r.pressure_tolerance = reference_tolerance;
      reference.emplace(grid, air, b, r);
      reference->initialise_void_fraction(eps);
    }
    // CPU time besides wall: on the shared machine a loaded core stretches the wall time.
    auto cpu_seconds = [] {
      timespec ts{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
      return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    };
    double wall = 0, cpu = 0, simulated = 0, worst = 0, predictor = 0, pressure = 0;
    long iterations = 0, sweeps = 0;
    for (int s = 0; s < steps; ++s) {
      double dt = std::min(0.9 * gas.max_stable_dt(), 1e-3);
      if (reference) {
        dt = std::min(dt, 0.9 * reference->max_stable_dt());
        reference->set_void_fraction(eps);
        reference->step(dt, &exchange);
      }
      gas.set_void_fraction(eps);
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = cpu_seconds();
      const StepReport r = gas.step(dt, &exchange);
      cpu += cpu_seconds() - c0;
      wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      simulated += dt;
      iterations += r.pressure_iterations;
      sweeps += r.momentum_sweeps;
      predictor += r.predictor_wall_s;
      pressure += r.pressure_wall_s;
      if (r.inflow_m3_s > 0) worst = std::max(worst, r.max_continuity_residual_m3_s / r.inflow_m3_s);
    }
    std::printf("gas step, %zu cells, tolerance %g: %.4f s wall (%.4f s CPU) per step, %.1f pressure iterations per "
                "step, dt %.2e s (mean), worst cell imbalance %.2e of the inflow; gas alone %.0f s wall per simulated s\n",
                n, tolerance, wall / steps, cpu / steps, static_cast<double>(iterations) / steps, simulated / steps,
                worst, wall / simulated);
    std::printf("  %s predictor at Courant %g: %.4f s wall per step (%.1f sweeps), pressure solve %.4f s wall per step\n",
                implicit ? "implicit" : "explicit", settings.max_courant, predictor / steps,
                static_cast<double>(sweeps) / steps, pressure / steps);
    if (reference) {
      double dp = 0, dg = 0, g_ref = 0, du = 0, u_ref = 0;
      for (size_t c = 0; c < n; ++c) dp = std::max(dp, std::abs(gas.pressure()[c] - reference->pressure()[c]));
      for (int kz = 0; kz < grid.n(2); ++kz)
        for (int j = 0; j < grid.n(1); ++j)
          for (int i = 0; i < grid.n(0); ++i) {
            const Vec3 a = gas.cell_pressure_gradient({i, j, kz}), r = reference->cell_pressure_gradient({i, j, kz});
            for (int x = 0; x < 3; ++x) {
              dg = std::max(dg, std::abs(a[x] - r[x]));
              g_ref = std::max(g_ref, std::abs(r[x]));
            }
          }
      for (int axis = 0; axis < 3; ++axis)
        for (size_t f = 0; f < gas.velocity().component[axis].size(); ++f) {
          du = std::max(du, std::abs(gas.velocity().component[axis][f] - reference->velocity().component[axis][f]));
          u_ref = std::max(u_ref, std::abs(reference->velocity().component[axis][f]));
        }
      std::printf("  against tolerance %g after %d steps: largest |dp| %.3g Pa, |d grad p| %.3g Pa/m (%.2g of the "
                  "largest |grad p| %.3g Pa/m), |du| %.3g m/s (%.2g of the largest |u| %.3g m/s)\n",
                  reference_tolerance, steps, dp, dg, dg / g_ref, g_ref, du, du / u_ref, u_ref);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_cfd_gas_step: %s\n", e.what());
    return 1;
  }
}

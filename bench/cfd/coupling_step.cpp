// Cost of the coupling's two calls per coupled step on the full spouted bed of Table 3.6 (26 x 14 x 167
// cells, the settled 44,800-bead bed of bench/cfd/full_bed_speed.sh): Coupling::deposit (kernel weights,
// solid volume, void fraction) and Coupling::forces (gas sampled per cell, BVK drag, exchange scatter).
// The gas is first run for a few coupled steps (60 m/s spout, 2.5 m/s background) so that the forces see a
// flow; the particles get small random velocities so that the exchange carries them. Prints wall and CPU
// time per call and a checksum of the results (equal for every run with the same thread count; across
// thread counts equal up to round-off).
//
//   bench_cfd_coupling [--positions settled.csv] [--repeats 40] [--threads 0] [--gas-steps 5]
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>

#include "cor/cfd/coupling.hpp"
#include "cor/dem/insertion.hpp"

int main(int argc, char** argv) {
  using namespace cor::cfd;
  std::string positions_path = std::string(COR_SOURCE_DIR) + "/out/bench/cfd_full/settled/settled.csv";
  int repeats = 40, threads = 0, gas_steps = 5;
  CLI::App app("the coupling's deposit and forces on the settled full spouted bed");
  app.add_option("--positions", positions_path, "settled bed (x_m,y_m,z_m,radius_m)")->capture_default_str();
  app.add_option("--repeats", repeats, "calls of each")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--threads", threads, "coupling threads (0: all cores)")->check(CLI::Range(0, 256))->capture_default_str();
  app.add_option("--gas-steps", gas_steps, "coupled gas steps before timing")->check(CLI::Range(0, 1000))->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    const std::vector<cor::dem::PositionRow> rows = cor::dem::read_positions(positions_path);
    std::vector<Vec3> x, v;
    std::vector<double> r;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> speed(-0.05, 0.05);
    for (const auto& row : rows) {
      x.push_back({row.position.x, row.position.y, row.position.z});
      v.push_back({speed(rng), speed(rng), speed(rng)});
      r.push_back(row.radius_m > 0 ? row.radius_m : 2.02e-3);
    }
    const ParticleView view{x, v, r};

    const Grid grid(GridSpec{{26, 14, 167}, {0, 0, 0}, {0.154, 0.084, 1.0}});
    Boundaries b;
    b.background_velocity_m_s = 2.5;
    b.patches.push_back({"spout", 0.077 - 0.011, 0.077 + 0.011, 0.042 - 0.0055, 0.042 + 0.0055, 60.0});
    GasSolver gas(grid, GasProperties{}, b);
    const BvkDrag drag;
    CouplingSettings settings;
    settings.threads = threads;
    Coupling coupling(grid, drag, settings);
    MomentumExchange exchange(grid);
    ParticleForces forces;
    coupling.deposit(view);
    gas.initialise_void_fraction(coupling.void_fraction());
    for (int s = 0; s < gas_steps; ++s) {
      coupling.forces(view, gas, exchange, forces);
      gas.set_void_fraction(coupling.void_fraction());
      gas.step(std::min(0.9 * gas.max_stable_dt(), 1e-3), &exchange);
    }

    auto cpu_seconds = [] {
      timespec ts{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
      return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    };
    auto now = [] { return std::chrono::steady_clock::now(); };
    double deposit_wall = 0, deposit_cpu = 0, forces_wall = 0, forces_cpu = 0;
    for (int i = 0; i < repeats; ++i) {
      auto t0 = now();
      double c0 = cpu_seconds();
      coupling.deposit(view);
      deposit_cpu += cpu_seconds() - c0;
      deposit_wall += std::chrono::duration<double>(now() - t0).count();
      t0 = now();
      c0 = cpu_seconds();
      coupling.forces(view, gas, exchange, forces);
      forces_cpu += cpu_seconds() - c0;
      forces_wall += std::chrono::duration<double>(now() - t0).count();
    }
    double check_eps = 0, check_beta = 0, check_force = 0;
    for (double e : coupling.void_fraction()) check_eps += e;
    for (size_t c = 0; c < exchange.beta.size(); ++c)
      check_beta += exchange.beta[c] + exchange.beta_velocity[0][c] + exchange.beta_velocity[1][c] +
                    exchange.beta_velocity[2][c];
    for (size_t p = 0; p < x.size(); ++p)
      for (int a = 0; a < 3; ++a) check_force += forces.drag[p][a] + forces.pressure_gradient[p][a];
    std::printf("coupling, %zu particles, %zu cells, threads %d (0: all): deposit %.3f ms wall (%.3f ms CPU), forces "
                "%.3f ms wall (%.3f ms CPU) per call\n",
                x.size(), grid.cell_count(), threads, 1e3 * deposit_wall / repeats, 1e3 * deposit_cpu / repeats,
                1e3 * forces_wall / repeats, 1e3 * forces_cpu / repeats);
    std::printf("  checksums: sum eps %.17g, sum exchange %.17g, sum forces %.17g, clipped %.17g\n", check_eps,
                check_beta, check_force, coupling.clipped_solids_volume());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_cfd_coupling: %s\n", e.what());
    return 1;
  }
}

// DEM cost against particle count: particle-steps per second of a dense bed at rest under gravity (about
// six contacts per sphere: a jittered simple-cubic packing of 4 mm glass beads, the peer settle case's
// material and LSD law or Hertz-Mindlin, in a box of walls), for N ~ 1e3, 1e4, 1e5 on 1 and 2 threads, and the memory per
// particle (the growth of the process's resident set from before the particles were made to after the
// run, divided by N: everything the engine keeps, the neighbour list and contact histories included).
// Prints a table; a benchmark, not a test. Measure on an otherwise idle machine.
//
//   bench_dem_scaling [STEPS 300] [MAX_N 100000] [lsd | hertz_mindlin]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <malloc.h>
#include <random>
#include <string>

#include "cor/dem/restitution.hpp"
#include "cor/dem/simulation.hpp"

namespace {

using namespace cor::dem;

// The resident set size in bytes (/proc/self/statm, field 2, in pages).
double resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  double size = 0, resident = 0;
  statm >> size >> resident;
  return resident * 4096.0;
}

// The process's CPU time in s (all threads): beside the wall time it shows how much of the machine the
// run had (on a loaded machine wall time exceeds CPU time / threads).
double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

constexpr double kDiameter = 0.004;

SimulationSetup dense_bed(int side, bool hertz) {
  SimulationSetup s;
  if (hertz) {
    // Glass (E 63 GPa, nu 0.22, two beads of it), dt from the law's contact time at 1 m/s (t_c / 50).
    HertzMindlinParameters& c = s.contact.emplace<HertzMindlinParameters>();
    const double E = 63e9, nu = 0.22, G = E / (2 * (1 + nu));
    c.effective_modulus_Pa = E / (2 * (1 - nu * nu));
    c.effective_shear_modulus_Pa = G / (2 * (2 - nu));
    c.mu = 0.3;
    c.max_impact_speed_mps = 1.0;
  } else {
    LsdParameters& c = s.contact.emplace<LsdParameters>();
    c.kn_N_per_m = 1e4;
    c.kt_N_per_m = 2.0 / 7.0 * c.kn_N_per_m;
    c.mu = 0.3;
    s.dt_s = 5e-6;
  }
  s.restitution = make_restitution(RestitutionSpec::constant(0.9), {"default"});
  s.skin_m = 0.0008;
  // Spacing 0.3% under the diameter (overlaps of 0.6% of the radius, under the 1% start tolerance):
  // every bead touches its six lattice neighbours; a jitter of 0.05% of d breaks the lattice's symmetry.
  const double spacing = 0.997 * kDiameter, jitter = 0.0005 * kDiameter;
  std::mt19937_64 random(12345);
  std::uniform_real_distribution<double> offset(-jitter, jitter);
  // The outer beads touch the side walls (the jitter's overlaps with them are within the start tolerance).
  const double width = (side - 1) * spacing + kDiameter;
  for (int k = 0; k < side; ++k)
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        Particle p;
        p.position = {0.5 * kDiameter + i * spacing + offset(random), 0.5 * kDiameter + j * spacing + offset(random),
                      0.5 * kDiameter + k * spacing + std::abs(offset(random))};
        p.radius_m = 0.5 * kDiameter;
        p.density_kg_m3 = 2500;
        s.particles.push_back(p);
      }
  const Vec3 lo{0, 0, 0}, hi{width, width, 2 * side * kDiameter};
  s.walls = box_walls(lo, hi, 0, true);
  s.domain = {lo, hi};
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const long steps = argc > 1 ? std::atol(argv[1]) : 300;
  const double max_n = argc > 2 ? std::atof(argv[2]) : 1e5;
  const std::string law = argc > 3 ? argv[3] : "lsd";
  if (steps <= 0 || !(max_n >= 1) || (law != "lsd" && law != "hertz_mindlin")) {
    std::fprintf(stderr, "usage: %s [STEPS > 0] [MAX_N >= 1] [lsd | hertz_mindlin]\n", argv[0]);
    return 2;
  }
  auto load = [] {
    std::ifstream in("/proc/loadavg");
    std::string one;
    in >> one;
    return one;
  };
  std::printf("dense bed of 4 mm beads (%s, e 0.9, mu 0.3), %ld timed steps; load average %s at start\n",
              law == "lsd" ? "LSD k_n 1e4 N/m, dt 5e-6 s" : "Hertz-Mindlin glass, dt t_c/50 at 1 m/s", steps,
              load().c_str());
  std::printf("%10s %8s %10s %9s %12s %16s %16s %15s\n", "particles", "threads", "contacts", "wall_s", "us_per_step",
              "cpu_us_per_step", "particle_steps_s", "bytes_per_part");
  for (const double target : {1e3, 1e4, 1e5}) {
    if (target > max_n) break;
    const int side = static_cast<int>(std::lround(std::cbrt(target)));
    for (const int threads : {1, 2}) {
      try {
        malloc_trim(0);  // the previous run's freed memory back to the system, so that rss0 excludes it
        const double rss0 = resident_bytes();
        SimulationSetup setup = dense_bed(side, law == "hertz_mindlin");
        setup.threads = threads;
        Simulation sim(std::move(setup));
        sim.run(std::max(20L, steps / 5));  // warm-up: the bed takes up its gravity load, the list settles
        const double cpu0 = cpu_seconds();
        const auto start = std::chrono::steady_clock::now();
        sim.run(steps);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const double cpu = cpu_seconds() - cpu0;
        const double n = static_cast<double>(sim.size());
        const double bytes = (resident_bytes() - rss0) / n;
        std::printf("%10zu %8d %10zu %9.3f %12.1f %16.1f %16.3e %15.0f\n", sim.size(), sim.threads(),
                    sim.particle_contacts() + sim.wall_contacts(), wall, 1e6 * wall / static_cast<double>(steps),
                    1e6 * cpu / static_cast<double>(steps), n * static_cast<double>(steps) / wall, bytes);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
      }
    }
  }
  std::printf("load average %s at the end\n", load().c_str());
  return 0;
}

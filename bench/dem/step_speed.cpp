// Cost of one DEM step of a case (e.g. the settled full spouted bed: a case JSON whose "dem" section reads
// settled.csv). Runs a few warm-up steps, then times STEPS steps and prints wall and CPU (process) time per
// step, the neighbour-list builds and the energies; optionally writes the final positions, velocities and
// angular velocities (input order, %.17g) for a before/after comparison.
//
//   bench_dem_step CASE.json [STEPS 200] [THREADS 1] [DUMP.csv]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cor/dem/case.hpp"

int main(int argc, char** argv) {
  using namespace cor::dem;
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CASE.json [STEPS] [THREADS] [DUMP.csv]\n", argv[0]);
    return 2;
  }
  const std::filesystem::path path = argv[1];
  const long steps = argc > 2 ? std::atol(argv[2]) : 200;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 1;
  try {
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("dem")) j = j["dem"];
    Case c = case_from_json(j, path.parent_path(), path.stem().string());
    c.setup.threads = threads;
    Simulation sim(std::move(c.setup));
    const long builds0 = sim.neighbor_builds();
    auto cpu = [] {
      timespec t{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
      return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
    };
    const double cpu0 = cpu();
    const auto wall0 = std::chrono::steady_clock::now();
    sim.run(steps);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const double cpu_s = cpu() - cpu0;
    const Energies e = sim.energies();
    std::printf("particles %zu threads %d steps %ld: %.3f ms wall, %.3f ms CPU per step; %ld list builds; "
                "%zu pair / %zu wall contacts\n",
                sim.size(), sim.threads(), steps, 1e3 * wall / static_cast<double>(steps),
                1e3 * cpu_s / static_cast<double>(steps), sim.neighbor_builds() - builds0, sim.particle_contacts(),
                sim.wall_contacts());
    std::printf("energies J: translational %.17g rotational %.17g gravitational %.17g elastic %.17g\n",
                e.translational_J, e.rotational_J, e.gravitational_J, e.elastic_J);
    if (argc > 4) {
      std::FILE* f = std::fopen(argv[4], "w");
      if (!f) throw std::runtime_error(std::string("cannot write ") + argv[4]);
      for (size_t i = 0; i < sim.size(); ++i) {
        const Vec3 &x = sim.positions()[i], &v = sim.velocities()[i], &w = sim.angular_velocities()[i];
        std::fprintf(f, "%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", sim.ids()[i], x.x, x.y, x.z,
                     v.x, v.y, v.z, w.x, w.y, w.z);
      }
      std::fclose(f);
    }
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "error: %s\n", ex.what());
    return 1;
  }
  return 0;
}

// pair_style gran/cor and fix wall/gran/cor in LAMMPS (cor-lammps under mpirun, 1 and 2 ranks), against the
// bundled DEM's free fall and the restitution law itself; contact history across sub-domains; errors of
// decks that do not fit their table or materials; `cor dem export-lammps` run by cor-lammps against
// `cor dem run`.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cor/common/csv.hpp"
#include "cor/common/files.hpp"
#include "cor/dem/case.hpp"
#include "cor/dem/freefall.hpp"
#include "cor/dem/lammps_export.hpp"
#include "cor/dem/run.hpp"
#include "cor/dem/restitution.hpp"
#include "cor/fitting/table.hpp"
#include "temp_path.hpp"

namespace fs = std::filesystem;

namespace {

constexpr double kRadius = 0.002, kDensity = 2500, kG = 9.81;

struct LammpsRun {
  int status = -1;
  std::string output;  // screen output (LAMMPS's messages)
};

// cor-lammps on `ranks` MPI ranks in `dir` with `deck` as its input; ranks 0: without mpirun (a singleton
// MPI process, quicker to start).
LammpsRun run_lammps(const fs::path& dir, const std::string& deck, int ranks) {
  cor::write_file_atomic(dir / "in.test", deck);
  const std::string launcher = ranks > 0 ? std::string(COR_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " +
                                               std::to_string(ranks) + " "
                                         : std::string();
  // Under the ASan build, OpenMPI's own allocations that live until exit would be reported as leaks: the
  // leak check is off for cor-lammps (the address checks stay on).
  const std::string command = "cd '" + dir.string() + "' && ASAN_OPTIONS=detect_leaks=0 " + launcher + COR_LAMMPS_EXE +
                              " -in in.test -log none > screen.txt 2>&1";
  const int status = std::system(command.c_str());
  LammpsRun r;
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = cor::read_text_file(dir / "screen.txt");
  return r;
}

std::vector<std::vector<double>> numbers(const fs::path& file) {
  std::vector<std::vector<double>> rows;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::vector<double> row;
    for (double v; s >> v;) row.push_back(v);
    rows.push_back(row);
  }
  return rows;
}

struct Contact {
  long step = 0, id_a = 0, id_b = 0;
  double impact_speed = 0, e = 0;
};
std::vector<Contact> contacts(const fs::path& file) {
  const cor::CsvTable t = cor::read_csv(file);
  std::vector<Contact> out;
  const size_t step = t.column("step"), id_a = t.column("id_a"), id_b = t.column("id_b"),
               speed = t.column("impact_speed_mps"), e = t.column("e");
  for (size_t r = 0; r < t.size(); ++r)
    out.push_back({static_cast<long>(t.number(r, step)), static_cast<long>(t.number(r, id_a)),
                   static_cast<long>(t.number(r, id_b)), t.number(r, speed), t.number(r, e)});
  return out;
}

std::string header(const std::string& processors) {
  return "units si\natom_style sphere\natom_modify map array\nboundary f f f\nnewton off\ncomm_modify vel yes\n"
         "processors " + processors + "\n";
}

// --- free fall: glass on steel, the dynamic law -------------------------------------------------------------

constexpr double kKn = 1e5;
const std::vector<double> kHeights{0.05, 0.2, 0.5, 1.0};  // bottom above the plate at release, m

// Each sphere starts 0.2 mm above the plate with the speed of a fall from its height (velocity Verlet is
// exact under constant gravity, so the impact is that of the full fall), side by side in x so that two
// ranks hold two each.
std::string freefall_deck(double dt) {
  std::ostringstream d;
  d.precision(17);
  d << header("* 1 1") << "region box block -0.02 0.02 -0.005 0.005 -0.001 0.01 units box\ncreate_box 1 box\n";
  const double gap = 2e-4;
  for (size_t k = 0; k < kHeights.size(); ++k)
    d << "create_atoms 1 single " << -0.015 + 0.01 * static_cast<double>(k) << " 0 " << kRadius + gap << " units box\n";
  d << "set type 1 diameter " << 2 * kRadius << " density " << kDensity << "\n";
  for (size_t k = 0; k < kHeights.size(); ++k)
    d << "set atom " << k + 1 << " vz " << -std::sqrt(2 * kG * (kHeights[k] - gap)) << "\n";
  d << "pair_style gran/cor " << kKn << " NULL 0.3 restitution table default\npair_coeff * * glass\n"
    << "fix wall all wall/gran/cor " << kKn << " NULL 0.3 material steel zplane 0.0 NULL\n"
    << "neighbor 0.0005 bin\nneigh_modify delay 0 every 1 check yes\ntimestep " << dt << "\n"
    << "fix grav all gravity " << kG << " vector 0 0 -1\nfix integ all nve/sphere\n";
  std::string line = "fix out all print 1 \"";
  for (size_t k = 1; k <= kHeights.size(); ++k) {
    d << "variable z" << k << " equal z[" << k << "]\nvariable v" << k << " equal vz[" << k << "]\n";
    line += "${z" + std::to_string(k) + "} ${v" + std::to_string(k) + "} ";
  }
  d << line << "\" file drops.txt screen no\n";
  d << "run " << static_cast<long>(std::ceil(6e-4 / dt)) << "\ncor_summary summary.json contacts contacts.csv\n";
  return d.str();
}

cor::dem::FreefallSetup freefall_setup(double dt) {
  cor::dem::FreefallSetup s;
  s.diameter_m = 2 * kRadius;
  s.density_kg_m3 = kDensity;
  s.kn_N_per_m = kKn;
  s.mu = 0.3;
  s.dt_s = dt;
  s.particle_material = "glass";
  s.plate_material = "steel";
  s.gravity_mps2 = kG;
  return s;
}

std::shared_ptr<const cor::dem::RestitutionModel> glass_on_steel() {
  cor::dem::RestitutionSpec spec;
  spec.kind = "table";
  return cor::dem::make_restitution(spec, {"glass", "steel"});
}

struct Bounce {
  double v_impact = 0, e_recorded = 0, e_effective = 0;
};

// Per sphere: the first-overlap record and the rebound speed at the first step without overlap.
std::vector<Bounce> freefall_bounces(const fs::path& dir) {
  const auto rows = numbers(dir / "drops.txt");
  const auto records = contacts(dir / "contacts.csv");
  std::vector<Bounce> out;
  for (size_t k = 0; k < kHeights.size(); ++k) {
    Bounce b;
    for (const Contact& c : records)
      if (c.id_a == static_cast<long>(k + 1)) b.v_impact = c.impact_speed, b.e_recorded = c.e;
    bool touched = false;
    for (const auto& row : rows) {
      const double bottom = row[2 * k] - kRadius;
      if (bottom < 0) touched = true;
      if (touched && bottom >= 0) {
        b.e_effective = row[2 * k + 1] / b.v_impact;
        break;
      }
    }
    out.push_back(b);
  }
  return out;
}

TEST(LammpsFreefall, DynamicLawEqualsDemFreefallAndTheLawOnOneAndTwoRanks) {
  // dt = t_c / 1000 (t_c of the undamped wall contact): LAMMPS damps with the half-step velocity, whose
  // O(dt / t_c) error in e is 0.15% at t_c / 200 (cor dem freefall's default) for the 1 m drop.
  const double mass = kDensity * 4.0 / 3.0 * M_PI * kRadius * kRadius * kRadius;
  const double dt = M_PI * std::sqrt(mass / kKn) / 1000;
  const auto law = glass_on_steel();
  std::map<int, std::vector<Bounce>> by_ranks;
  for (int ranks : {1, 2}) {
    const fs::path dir = cor::test::fresh_dir("lammps_freefall_" + std::to_string(ranks));
    const LammpsRun r = run_lammps(dir, freefall_deck(dt), ranks);
    ASSERT_EQ(r.status, 0) << r.output;
    by_ranks[ranks] = freefall_bounces(dir);
    const auto summary = nlohmann::json::parse(cor::read_text_file(dir / "summary.json"));
    EXPECT_EQ(summary["first_overlap_e"]["wall_contacts"].get<long>(), static_cast<long>(kHeights.size()));
  }
  for (size_t k = 0; k < kHeights.size(); ++k) {
    const cor::dem::DropResult dem_drop = cor::dem::simulate_drop(freefall_setup(dt), kHeights[k], law);
    for (int ranks : {1, 2}) {
      const Bounce& b = by_ranks[ranks][k];
      SCOPED_TRACE("h = " + std::to_string(kHeights[k]) + " m, " + std::to_string(ranks) + " rank(s)");
      // Impact speed: the fall's sqrt(2 g h) to within one step of gravity.
      EXPECT_NEAR(b.v_impact, std::sqrt(2 * kG * kHeights[k]), kG * dt);
      // e fixed at first overlap is the law's at that speed (the same code: to round-off).
      cor::dem::ImpactInfo impact;
      impact.normal_speed_mps = b.v_impact;
      impact.material_b = 1;
      impact.partner_is_wall = true;
      EXPECT_NEAR(b.e_recorded, law->coefficient(impact), 1e-14);
      // The effective COR of the bounce: as the bundled DEM's free fall and as the law, within 0.1%.
      EXPECT_NEAR(b.e_effective / dem_drop.cor_effective, 1.0, 1e-3);
      EXPECT_NEAR(b.e_effective / b.e_recorded, 1.0, 1e-3);
    }
    // The decomposition does not change a sphere's bounce.
    EXPECT_NEAR(by_ranks[1][k].e_effective, by_ranks[2][k].e_effective, 1e-12);
  }
}

// --- a contact crossing a sub-domain boundary keeps its history -----------------------------------------------

// Two glass spheres closing along y at 1 m/s while both drift at 1 m/s in x, timed so that they cross
// x = 0 (the boundary between the two ranks' sub-domains) in the middle of their contact; neighbour lists
// (and so migrations) are rebuilt at every step.
std::string crossing_deck(double dt, long steps) {
  std::ostringstream d;
  d.precision(17);
  const double gap = 5e-5, t_touch = 2 * gap / 1.0, t_c = 2.03e-4;
  const double x_mid = -1.0 * (t_touch + 0.5 * t_c);
  d << header("* 1 1") << "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01 units box\ncreate_box 1 box\n"
    << "create_atoms 1 single " << x_mid - 5e-5 << ' ' << -(kRadius + gap) << " 0 units box\n"
    << "create_atoms 1 single " << x_mid + 5e-5 << ' ' << kRadius + gap << " 0 units box\n"
    << "set type 1 diameter " << 2 * kRadius << " density " << kDensity << "\n"
    << "velocity all set 1.0 0 0 units box\nset atom 1 vy 0.5\nset atom 2 vy -0.5\n"
    << "pair_style gran/cor 1e4 NULL 0.3 restitution table default\npair_coeff * * glass\n"
    << "neighbor 0.0005 bin\nneigh_modify delay 0 every 1 check no\ntimestep " << dt << "\n"
    << "fix integ all nve/sphere\n"
    << "variable x1 equal x[1]\nvariable x2 equal x[2]\nvariable y1 equal y[1]\nvariable y2 equal y[2]\n"
    << "variable v1 equal vy[1]\nvariable v2 equal vy[2]\n"
    << "fix out all print 1 \"$(step) ${x1} ${x2} ${y1} ${y2} ${v1} ${v2}\" file path.txt screen no\n"
    << "run " << steps << "\ncor_summary summary.json contacts contacts.csv\n";
  return d.str();
}

TEST(LammpsHistory, ContactCrossingSubdomainBoundaryKeepsItsE) {
  const double dt = 1e-6;
  std::map<int, std::vector<std::vector<double>>> paths;
  for (int ranks : {1, 2}) {
    const fs::path dir = cor::test::fresh_dir("lammps_crossing_" + std::to_string(ranks));
    const LammpsRun r = run_lammps(dir, crossing_deck(dt, 500), ranks);
    ASSERT_EQ(r.status, 0) << r.output;
    const auto records = contacts(dir / "contacts.csv");
    // One first overlap for the one contact: e drawn once, not again after the migration.
    ASSERT_EQ(records.size(), 1u) << ranks << " rank(s)";
    const Contact& c = records[0];
    // The normal component of the 1 m/s closing speed (the centres are 0.1 mm apart in x).
    EXPECT_NEAR(c.impact_speed, std::sqrt(1 - std::pow(1e-4 / (2 * kRadius), 2)), 1e-6);
    paths[ranks] = numbers(dir / "path.txt");
    // The contact spans the boundary: sphere 1 left of x = 0 at first overlap, right of it at the end.
    const auto& path = paths[ranks];
    double x_start = 0, x_end = 0, v_rel_end = 0;
    bool started = false;
    for (const auto& row : path) {
      const double dy = row[4] - row[3], dx = row[2] - row[1];
      const bool overlap = dx * dx + dy * dy < 4 * kRadius * kRadius;
      if (static_cast<long>(row[0]) == c.step) x_start = row[1], started = true;
      if (started && !overlap && row[0] > c.step) {
        x_end = row[1];
        v_rel_end = row[6] - row[5];
        break;
      }
    }
    EXPECT_LT(x_start, 0);
    EXPECT_GT(x_end, 0);
    // The rebound is the e of the first overlap (binary collision, no gravity; O(dt) at t_c / 200).
    EXPECT_NEAR(v_rel_end / c.impact_speed, c.e, 2e-3 * c.e);
  }
  // Bit for bit would be too strict across decompositions (summation order); to round-off is not.
  ASSERT_EQ(paths[1].size(), paths[2].size());
  for (size_t k = 0; k < paths[1].size(); ++k)
    for (size_t m = 1; m < paths[1][k].size(); ++m) ASSERT_NEAR(paths[1][k][m], paths[2][k][m], 1e-12);
}

// --- decks that do not fit their table or materials ------------------------------------------------------------

std::string error_deck(int ntypes, const std::string& pair_style, const std::string& pair_coeff,
                       const std::string& wall_material = "steel") {
  std::ostringstream d;
  d << header("* * *") << "region box block 0 0.01 0 0.01 0 0.01 units box\ncreate_box " << ntypes << " box\n"
    << "create_atoms 1 single 0.005 0.005 0.005 units box\nset type 1 diameter 0.004 density 2500\n"
    << "pair_style " << pair_style << "\npair_coeff " << pair_coeff << "\n"
    << "fix wall all wall/gran/cor 1e4 NULL 0.3 material " << wall_material << " zplane 0.0 NULL\n"
    << "timestep 1e-6\nfix integ all nve/sphere\nrun 1\n";
  return d.str();
}

// The error decks start at once (each LAMMPS start-up mostly waits for MPI), then each is checked.
class ErrorDecks {
 public:
  void add(const std::string& name, const std::string& deck, const std::string& message) {
    const fs::path dir = cor::test::fresh_dir("lammps_error_" + name);
    runs_.push_back({name, message, std::async(std::launch::async, [dir, deck] { return run_lammps(dir, deck, 0); })});
  }
  void check() {
    for (auto& [name, message, future] : runs_) {
      const LammpsRun r = future.get();
      EXPECT_NE(r.status, 0) << name;
      EXPECT_NE(r.output.find("ERROR"), std::string::npos) << r.output;
      EXPECT_NE(r.output.find(message), std::string::npos) << "expected '" << message << "' in:\n" << r.output;
    }
  }

 private:
  struct Pending {
    std::string name, message;
    std::future<LammpsRun> result;
  };
  std::vector<Pending> runs_;
};

TEST(LammpsErrors, DecksThatDoNotFitTheirTableOrMaterialsAreRefusedByName) {
  ErrorDecks decks;
  const std::string table = "gran/cor 1e4 NULL 0.3 restitution table default";
  decks.add("count", error_deck(2, table, "* * glass"), "one material per atom type (2 atom types, 1 materials given)");
  decks.add("unknown", error_deck(1, table, "* * unobtanium"), "unknown material 'unobtanium'");
  decks.add("wall_unknown", error_deck(1, table, "* * glass", "adamantium"), "unknown material 'adamantium'");
  decks.add("temperature", error_deck(1, table, "* * steel temperature 400"),
               "has no temperature factor for steel or steel");
  decks.add("temperature_count", error_deck(2, table, "* * glass steel temperature 400"),
               "temperature needs one value per atom type (2 atom types, 1 values given)");
  decks.add("missing_table", error_deck(1, "gran/cor 1e4 NULL 0.3 restitution table no_such_table.json", "* * glass"),
               "no_such_table.json");
  // A table fitted on stiff pairs only: glass on glass (E* 38.9 GPa) and on steel (57 GPa) lie outside it.
  const fs::path dir = cor::test::fresh_dir("lammps_error_band_table");
  cor::fitting::CoefficientTable stiff = cor::fitting::CoefficientTable::thesis_default();
  stiff.bands.resize(1);
  stiff.bands[0].E_star_lo_GPa = 100;
  stiff.bands[0].E_star_hi_GPa = 400;
  stiff.save_json(dir / "stiff.json");
  decks.add("band", error_deck(1, "gran/cor 1e4 NULL 0.3 restitution table " + (dir / "stiff.json").string(), "* * glass"),
               "has no E* band holding glass/glass");
  decks.add("keyword", error_deck(1, "gran/cor 1e4 NULL 0.3 restitution table default e_maxx 0.9", "* * glass"),
               "unknown keyword 'e_maxx'");
  decks.add("wall_style", "units si\natom_style sphere\nregion box block 0 0.01 0 0.01 0 0.01 units box\n"
               "create_box 1 box\npair_style gran/cor 1e4 NULL 0.3\npair_coeff * * glass\n"
               "fix w all wall/gran/cor 1e4 NULL 0.3 material steel zcylinder 0.01\n",
               "only plane walls (xplane, yplane, zplane) are supported, got 'zcylinder'");
  decks.check();
}

// --- the same case on either engine ----------------------------------------------------------------------------

// 64 glass beads poured into a steel box with the dynamic law (e capped at 0.9 so that they settle within
// 0.6 s), damping at the half step as LAMMPS does.
nlohmann::json small_case() {
  return nlohmann::json::parse(R"({
    "domain": {"lo": [0, 0, 0], "hi": [0.02, 0.02, 0.1]},
    "walls": [{"type": "box", "lo": [0, 0, 0], "hi": [0.02, 0.02, 0.1], "open_top": true, "material": "steel"}],
    "particles": [{"insert": "lattice", "spacing_m": 0.0045, "region_lo": [0.002, 0.002, 0.004],
                   "region_hi": [0.018, 0.018, 0.024],
                   "perturbation": {"generator": "mt19937", "amplitude_m": [0.0003, 0.0003, 0.0003], "seed": 3},
                   "diameter_m": 0.003, "density_kg_m3": 2500, "material": "glass"}],
    "contact": {"kn_N_per_m": 2000, "mu": 0.3, "damping_at_half_step": true},
    "restitution": {"kind": "table", "e_max": 0.9},
    "time": {"dt_s": 1e-5, "duration_s": 0.6},
    "neighbor": {"skin_m": 0.0006},
    "output": {"series_every": 5000, "snapshots": false}
  })");
}

TEST(LammpsExport, ExportedCaseSettlesAsCorDemRunOnOneAndTwoRanks) {
  using namespace cor::dem;
  const fs::path dir = cor::test::fresh_dir("lammps_export_case");
  Case c = case_from_json(small_case(), dir, "small");
  export_lammps(c, dir / "deck");
  c.setup.threads = 1;
  c.setup_threads_auto = false;
  RunOptions options;
  options.out_dir = dir / "dem";
  options.progress = false;
  const auto dem_summary = run_case(c, options);
  const double z_dem = dem_summary["final_mean_z_m"].get<double>();

  RestitutionSpec spec;
  spec.kind = "table";
  spec.low_speed.e_max = 0.9;
  const auto law = make_restitution(spec, {"glass", "steel"});
  for (int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " rank(s)");
    const fs::path run_dir = dir / ("lammps_" + std::to_string(ranks));
    fs::create_directories(run_dir);
    for (const auto& f : fs::directory_iterator(dir / "deck")) fs::copy_file(f.path(), run_dir / f.path().filename());
    const LammpsRun r = run_lammps(run_dir, cor::read_text_file(run_dir / "in.lammps"), ranks);
    ASSERT_EQ(r.status, 0) << r.output;
    const auto summary = nlohmann::json::parse(cor::read_text_file(run_dir / "summary.json"));
    for (const char* key : {"particles", "steps", "wall_s", "particle_steps_per_s", "final_mean_z_m", "final_max_z_m"})
      EXPECT_TRUE(summary.contains(key)) << key;
    EXPECT_EQ(summary["particles"].get<long>(), dem_summary["particles"].get<long>());
    EXPECT_EQ(summary["steps"].get<long>(), dem_summary["steps"].get<long>());
    // The settled bed's mean height. Round-off grows in a many-body run, so the two engines' beds differ
    // in detail: with 64 beads one bead resting a layer higher moves the mean by d / 64 (1.6%). Allowed:
    // two such beads. (The 1% criterion on the 7840-bead peer case is bench/lammps/peer_settle.sh's.)
    EXPECT_NEAR(summary["final_mean_z_m"].get<double>(), z_dem, 2 * 0.003 / 64);
    // Every contact's e is the law's at its own impact speed for its pair of materials.
    const cor::CsvTable t = cor::read_csv(run_dir / "contacts.csv");
    ASSERT_GT(t.size(), 100u);
    const size_t speed = t.column("impact_speed_mps"), e = t.column("e"), wall = t.column("wall");
    for (size_t row = 0; row < t.size(); ++row) {
      ImpactInfo impact;
      impact.normal_speed_mps = t.number(row, speed);
      impact.partner_is_wall = !t.field(row, wall).empty();
      impact.material_b = impact.partner_is_wall ? 1 : 0;
      ASSERT_NEAR(t.number(row, e), law->coefficient(impact), 1e-14) << t.where(row);
    }
  }
}

}  // namespace

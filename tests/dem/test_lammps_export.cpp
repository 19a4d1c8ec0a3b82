// cor dem export-lammps's writer (dem/lammps_export): the deck says what the case says, the data file holds
// the case's particles exactly, and what does not map is refused by name. (Running the deck in LAMMPS is
// tests/lammps, built with the lammps module.)
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/dem/case.hpp"
#include "cor/dem/lammps_export.hpp"
#include "temp_path.hpp"

namespace {

using nlohmann::json;
using namespace cor::dem;

json base_case() {
  return json::parse(R"({
    "domain": {"lo": [0, 0, 0], "hi": [0.02, 0.03, 0.1]},
    "walls": [{"type": "box", "lo": [0, 0, 0], "hi": [0.02, 0.03, 0.1], "open_top": true, "material": "steel"}],
    "particles": [{"insert": "lattice", "spacing_m": 0.005, "region_lo": [0.002, 0.002, 0.01],
                   "region_hi": [0.018, 0.028, 0.03],
                   "perturbation": {"generator": "mt19937", "amplitude_m": [0.0002, 0.0002, 0.0002], "seed": 7},
                   "diameter_m": 0.003, "density_kg_m3": 2500, "material": "glass", "velocity_mps": [0, 0, -0.5]}],
    "contact": {"kn_N_per_m": 2000, "mu": 0.3, "eta_t_over_eta_n": 0.4},
    "restitution": {"kind": "table", "e_max": 0.97, "slow_speed_mps": 0.04},
    "time": {"dt_s": 1e-5, "duration_s": 0.0105}
  })");
}

std::string text(const std::filesystem::path& p) { return cor::read_text_file(p); }

TEST(LammpsExport, DeckAndDataFileSayWhatTheCaseSays) {
  const Case c = case_from_json(base_case(), ".", "export");
  const auto dir = cor::test::fresh_dir("lammps_export");
  const LammpsExport result = export_lammps(c, dir);
  EXPECT_EQ(result.steps, 1050);  // ceil(duration / dt), as cor dem run takes it
  EXPECT_DOUBLE_EQ(result.dt_s, 1e-5);
  const std::string in = text(dir / "in.lammps");
  EXPECT_NE(in.find("pair_style      gran/cor 2000 571.42857142857144 0.29999999999999999 restitution table default "
                    "e_max 0.96999999999999997 slow_speed 0.040000000000000001 bands nearest tangential_damping 0.4"),
            std::string::npos) << in;
  EXPECT_NE(in.find("pair_coeff      * * glass\n"), std::string::npos);
  // The open box: two x planes in one fix, two y planes in one, the floor alone (no lid).
  EXPECT_NE(in.find("material steel xplane 0 0.02 "), std::string::npos) << in;
  EXPECT_NE(in.find("material steel yplane 0 0.029999999999999999 "), std::string::npos) << in;
  EXPECT_NE(in.find("material steel zplane 0 NULL "), std::string::npos) << in;
  EXPECT_NE(in.find("run             1050\n"), std::string::npos);
  EXPECT_NE(in.find("fix             grav all gravity 9.8100000000000005 vector 0 0 -1\n"), std::string::npos);
  // The data file: every particle, positions to the last bit (17 significant digits read back exactly).
  std::istringstream data(text(dir / "particles.data"));
  std::string line;
  while (std::getline(data, line) && line.rfind("Atoms", 0) != 0) {}
  std::getline(data, line);
  for (size_t i = 0; i < c.setup.particles.size(); ++i) {
    ASSERT_TRUE(std::getline(data, line));
    std::istringstream row(line);
    long id = 0;
    int type = 0;
    double d = 0, rho = 0, x = 0, y = 0, z = 0;
    row >> id >> type >> d >> rho >> x >> y >> z;
    const Particle& p = c.setup.particles[i];
    EXPECT_EQ(id, static_cast<long>(i + 1));
    EXPECT_EQ(type, 1);
    EXPECT_EQ(d, 2 * p.radius_m);
    EXPECT_EQ(x, p.position.x);
    EXPECT_EQ(y, p.position.y);
    EXPECT_EQ(z, p.position.z);
  }
  EXPECT_NE(text(dir / "particles.data").find("\nVelocities\n\n1 0 0 -0.5 0 0 0\n"), std::string::npos);
}

void expect_refused(json j, const std::string& message) {
  const Case c = case_from_json(j, ".", "refused");
  const auto dir = cor::test::fresh_dir("lammps_export_refused");
  try {
    export_lammps(c, dir);
    ADD_FAILURE() << "no error; expected '" << message << "'";
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "in.lammps"));
}

TEST(LammpsExport, WhatDoesNotMapIsRefusedByName) {
  json tilted = base_case();
  tilted["walls"].push_back({{"type", "plane"}, {"name", "ramp"}, {"point", {0, 0, 0}}, {"normal", {0, 0.6, 0.8}}, {"material", "steel"}});
  expect_refused(tilted, "wall 'ramp'");
  json e_t = base_case();
  e_t["contact"]["e_t"] = 0.8;
  expect_refused(e_t, "contact.e_t");
  json two_temperatures = base_case();
  json hot = two_temperatures["particles"][0];
  hot["temperature_K"] = 400;
  hot["region_lo"] = {0.002, 0.002, 0.05};
  hot["region_hi"] = {0.018, 0.028, 0.06};
  two_temperatures["particles"].push_back(hot);
  expect_refused(two_temperatures, "particles of material 'glass' at different temperatures");
}

}  // namespace

// CFD-DEM case files and the run's outputs, on the reduced spouted bed of data_samples/dem (a few gas
// steps only: the full sample takes minutes; docs/cfd.md has its results).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <unistd.h>

#include "cor/cfd/case.hpp"
#include "cor/cfd/run.hpp"
#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "sanitized.hpp"

namespace {

using namespace cor::cfd;
namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kSample = fs::path(COR_SOURCE_DIR) / "data_samples/dem/spouted_small.json";

json sample_json() { return json::parse(cor::read_text_file(kSample)); }

CfdCase from(const json& j, const std::optional<std::string>& restitution = {}) {
  return cfd_case_from_json(j, kSample.parent_path(), "t", restitution);
}

TEST(CfdCase, SampleLoadsWithTheSlotOnTheGrid) {
  const CfdCase c = load_cfd_case(kSample);
  EXPECT_EQ(c.grid.cells[0], 8);
  EXPECT_DOUBLE_EQ(c.grid.hi.x, 0.088);
  ASSERT_EQ(c.boundaries.patches.size(), 1u);
  // The 22 x 11 mm slot covers exactly two cells by one: the inflow is the nominal one.
  const std::vector<double> inflow = bottom_inflow(c.boundaries, Grid(c.grid));
  const Grid g(c.grid);
  double q = 0;
  for (double u : inflow) q += u * g.face_area(2);
  EXPECT_NEAR(q, 1.5 * (0.088 * 0.033 - 0.022 * 0.011) + 20 * 0.022 * 0.011, 1e-12);
  EXPECT_EQ(c.dem.setup.particles.size(), 2916u);
}

TEST(CfdCase, RestitutionOverrideAndErrors) {
  EXPECT_EQ(from(sample_json(), "table").dem.restitution.kind, "table");
  EXPECT_DOUBLE_EQ(from(sample_json(), "constant:0.8").dem.restitution.constant_e, 0.8);
  EXPECT_THROW(from(sample_json(), "elastic"), cor::UsageError);
  json j = sample_json();
  j["gas"]["spuot"] = 1;
  EXPECT_THROW(from(j), cor::Error);
  j = sample_json();
  j["coupling"]["average_from_s"] = 5.0;
  EXPECT_THROW(from(j), cor::Error);
  j = sample_json();
  j["coupling"]["dem_steps_per_gas_step"] = 5000;
  EXPECT_THROW(from(j), cor::Error);
  j = sample_json();
  j["gas"]["spout"]["width_m"] = 0.2;  // wider than the floor
  EXPECT_THROW(from(j), cor::Error);
  j = sample_json();
  j["gas"]["pressure_tolerance"] = 0.01;  // not a converged solve
  EXPECT_THROW(from(j), cor::Error);
  j["gas"]["pressure_tolerance"] = 1e-7;
  EXPECT_DOUBLE_EQ(from(j).solver.pressure_tolerance, 1e-7);
}

TEST(CfdCase, ShortRunWritesTheContractOutputs) {
  json j = sample_json();
#ifdef COR_TEST_SANITIZED
  const double t = 0.0005;  // ~7 gas steps of ~3000 particles
#else
  const double t = 0.002;
#endif
  j["dem"]["threads"] = 1;  // two threads on a shared 2-core machine wait at every barrier
  j["dem"]["time"]["duration_s"] = t;
  j["coupling"]["duration_s"] = 2 * t;
  j["coupling"]["average_from_s"] = t / 2;
  j["coupling"]["series_every"] = 5;
  const CfdCase c = from(j);
  // Per process: a Release and a sanitizer build may run this test at the same time.
  const fs::path out = fs::temp_directory_path() / ("cor_test_cfd_case_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const json s = run_cfd_case(c, {out, false});
  EXPECT_EQ(s["status"], "ok");
  for (const char* key : {"bed_expansion_ratio", "dp_mean_Pa", "dp_std_Pa", "bed_weight_per_area_Pa",
                          "ke_translational_J", "ke_rotational_J"})
    EXPECT_TRUE(s.contains(key) && std::isfinite(s[key].get<double>())) << key;
  // Buoyant weight per floor area from the case's own numbers.
  const double v = 4.0 / 3.0 * std::numbers::pi * std::pow(0.00202, 3), rho_g = c.gas.density_kg_m3();
  EXPECT_NEAR(s["bed_weight_per_area_Pa"].get<double>(), 2916 * v * (2526 - rho_g) * 9.81 / (0.088 * 0.033), 1e-6);
  for (const char* f : {"series.csv", "profiles.csv", "summary.json", "pressure_drop.png", "profiles.png", "settled.csv"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const cor::CsvTable p = cor::read_csv(out / "profiles.csv");
  EXPECT_EQ(p.size(), 16u);  // 2 heights x 8 bins
  EXPECT_TRUE(p.has_column("height_m") && p.has_column("x_m") && p.has_column("vy_mps"));
  fs::remove_all(out);
}

}  // namespace

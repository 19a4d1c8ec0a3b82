// The contract end to end: `cor dem run data_samples/dem/spouted_small.json --summary S.json --out DIR`
// runs the coupled CFD-DEM case (the case has a gas section) and writes the summary keys and the velocity
// profiles; over a short window the spout already shows its sign pattern. The sample is copied with a
// shorter coupled time (the full one takes ~1.5 min; docs/cfd.md has its results).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cor/common/csv.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"
#include "sanitized.hpp"
#include "temp_path.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kSample = fs::path(COR_SOURCE_DIR) / "data_samples/dem/spouted_small.json";

int run(const std::string& arguments, const fs::path& log) {
  const std::string command = std::string(COR_EXE) + " " + arguments + " > " + log.string() + " 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The sample with its settled-bed file given by absolute path, so that the copy runs from a scratch folder.
json sample_copy(double coupled_s, double average_from_s) {
  json j = json::parse(cor::read_text_file(kSample));
  auto& group = j["dem"]["particles"][0];
  group["path"] = (kSample.parent_path() / group["path"].get<std::string>()).string();
  j["dem"]["time"]["duration_s"] = 0.002;
  j["coupling"]["duration_s"] = coupled_s;
  j["coupling"]["average_from_s"] = average_from_s;
  return j;
}

TEST(CfdCli, DemRunOnTheSpoutedSampleWritesTheContractAndShowsTheSpout) {
  const fs::path dir = cor::test::fresh_dir("cfd_cli");
#ifdef COR_TEST_SANITIZED
  const double t = 0.004, from = 0.002;  // keys and files only: the spout needs ~0.1 s
#else
  const double t = 0.25, from = 0.1;
#endif
  cor::write_file_atomic(dir / "spouted_small.json", sample_copy(t, from).dump(2));
  const fs::path summary = dir / "S.json", out = dir / "out";
  ASSERT_EQ(run("dem run " + (dir / "spouted_small.json").string() + " --summary " + summary.string() + " --out " +
                    out.string() + " --quiet",
                dir / "log.txt"),
            0)
      << cor::read_text_file(dir / "log.txt");
  const json s = json::parse(cor::read_text_file(summary));
  EXPECT_EQ(s["status"], "ok");
  for (const char* key : {"bed_expansion_ratio", "dp_mean_Pa", "dp_std_Pa", "bed_weight_per_area_Pa",
                          "ke_translational_J", "ke_rotational_J"})
    EXPECT_TRUE(s.contains(key) && s[key].is_number() && std::isfinite(s[key].get<double>())) << key;
  EXPECT_EQ(s, json::parse(cor::read_text_file(out / "summary.json")));

  const cor::CsvTable p = cor::read_csv(out / "profiles.csv");
  // column() throws for a missing column: the contract's columns are checked under the sanitizers too.
  [[maybe_unused]] const size_t ch = p.column("height_m"), cx = p.column("x_m"), cv = p.column("vy_mps");
  ASSERT_EQ(p.size(), 16u);  // 2 heights x 8 bins, x ascending within a height
#ifndef COR_TEST_SANITIZED
  // A spout at 0.03 m above the floor (half the settled bed): up over the slot (the two central bins of 8,
  // 22 mm of the 88 mm width), down in the annulus at both walls.
  for (size_t r = 0; r < 8; ++r) {
    ASSERT_DOUBLE_EQ(p.number(r, ch), 0.03);
    const double v = p.number(r, cv);
    if (r == 3 || r == 4) {
      EXPECT_GT(v, 0.05) << "centre bin at x = " << p.number(r, cx);
    }
    if (r == 0 || r == 7) {
      EXPECT_LT(v, 0.0) << "wall bin at x = " << p.number(r, cx);
    }
  }
#endif
  fs::remove_all(dir);
}

TEST(CfdCli, DemRunRefusesABadGasCaseWithTheField) {
  const fs::path dir = cor::test::fresh_dir("cfd_cli_bad");
  json j = sample_copy(0.01, 0.0);
  j["gas"]["spout"]["width_m"] = 0.5;  // wider than the 0.088 m floor
  cor::write_file_atomic(dir / "bad.json", j.dump(2));
  EXPECT_EQ(run("dem run " + (dir / "bad.json").string() + " --out " + (dir / "out").string() + " --quiet",
                dir / "log.txt"),
            1);
  EXPECT_NE(cor::read_text_file(dir / "log.txt").find("spout"), std::string::npos) << cor::read_text_file(dir / "log.txt");
  fs::remove_all(dir);
}

// A run that fails (here the first gas step breaks the Courant limit: 200 DEM steps of 1.5e-5 s per gas step,
// fixed) exits 1 with the reason and still leaves its outputs, the summary saying "failed".
TEST(CfdCli, DemRunThatFailsKeepsItsOutputsAndSaysWhy) {
  const fs::path dir = cor::test::fresh_dir("cfd_cli_fail");
  json j = sample_copy(0.01, 0.0);
  j["coupling"]["adaptive"] = false;
  j["coupling"]["dem_steps_per_gas_step"] = 200;
  cor::write_file_atomic(dir / "fail.json", j.dump(2));
  const fs::path out = dir / "out";
  EXPECT_EQ(run("dem run " + (dir / "fail.json").string() + " --summary " + (dir / "S.json").string() + " --out " +
                    out.string() + " --quiet",
                dir / "log.txt"),
            1);
  EXPECT_NE(cor::read_text_file(dir / "log.txt").find("Courant"), std::string::npos) << cor::read_text_file(dir / "log.txt");
  const json s = json::parse(cor::read_text_file(dir / "S.json"));
  EXPECT_EQ(s["status"], "failed");
  EXPECT_NE(s["error"].get<std::string>().find("Courant"), std::string::npos);
  for (const char* f : {"series.csv", "profiles.csv", "summary.json", "settled.csv"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  fs::remove_all(dir);
}

// `cor cfd compare` on a tiny case (a few ms coupled): one row per restitution holding that run's summary
// values; a run that fails is reported by name while the others finish (exit 1); a second call reuses the
// finished runs and runs the failed one again.
TEST(CfdCli, CompareTabulatesEachRunsSummaryReusesFinishedRunsAndNamesFailedOnes) {
  const fs::path dir = cor::test::fresh_dir("cfd_cli_compare");
#ifdef COR_TEST_SANITIZED
  const double t = 0.002, from = 0.001;
#else
  const double t = 0.004, from = 0.002;
#endif
  cor::write_file_atomic(dir / "tiny.json", sample_copy(t, from).dump(2));
  const fs::path out = dir / "out";
  const std::vector<std::string> names{"constant_0.97", "constant_0.8", "table"};
  const std::string command = "cfd compare " + (dir / "tiny.json").string() + " --out " + out.string() +
                              " --restitutions constant:0.97,constant:0.8,table --jobs 2";
  // constant_0.8 cannot make its snapshots folder: that run fails, the other two go on.
  fs::create_directories(out / "constant_0.8");
  cor::write_file_atomic(out / "constant_0.8" / "snapshots", "in the way\n");
  EXPECT_EQ(run(command, dir / "log1.txt"), 1) << cor::read_text_file(dir / "log1.txt");
  const std::string log1 = cor::read_text_file(dir / "log1.txt");
  EXPECT_NE(log1.find("constant_0.8: FAILED"), std::string::npos) << log1;
  cor::CsvTable table = cor::read_csv(out / "comparison.csv");
  ASSERT_EQ(table.size(), 3u);
  EXPECT_EQ(table.field(1, table.column("status")), "failed");
  EXPECT_EQ(table.field(0, table.column("status")), "ok");
  EXPECT_EQ(table.field(2, table.column("status")), "ok");

  fs::remove(out / "constant_0.8" / "snapshots");
  ASSERT_EQ(run(command, dir / "log2.txt"), 0) << cor::read_text_file(dir / "log2.txt");
  table = cor::read_csv(out / "comparison.csv");
  ASSERT_EQ(table.size(), 3u);
  for (size_t r = 0; r < 3; ++r) {
    EXPECT_EQ(table.field(r, table.column("run")), names[r]);
    EXPECT_EQ(table.field(r, table.column("status")), "ok");
    EXPECT_EQ(table.field(r, table.column("reused")), r == 1 ? "no" : "yes") << names[r];
    const json s = json::parse(cor::read_text_file(out / names[r] / "summary.json"));
    for (const char* key : {"bed_expansion_ratio", "dp_mean_Pa", "dp_std_Pa", "bed_weight_per_area_Pa", "dp_over_weight",
                            "ke_translational_J", "ke_rotational_J", "wall_time_s"})
      EXPECT_EQ(table.number(r, table.column(key)), s[key].get<double>()) << names[r] << " " << key;
    for (size_t h = 0; h < 2; ++h) {
      const std::string z = cor::format_double(s["profiles"]["heights_m"][h].get<double>());
      EXPECT_EQ(table.number(r, table.column("vy_centre_mps_z" + z)), s["profiles"]["centre_vy_mps"][h].get<double>());
      EXPECT_EQ(table.number(r, table.column("vy_wall_mps_z" + z)), s["profiles"]["wall_vy_mps"][h].get<double>());
    }
  }
  EXPECT_EQ(json::parse(cor::read_text_file(out / "table" / "summary.json"))["restitution"].get<std::string>().rfind(
                "constant", 0),
            std::string::npos);  // the dynamic law ran, not a constant
  const std::string md = cor::read_text_file(out / "comparison.md");
  for (const char* row : {"| constant:0.97 | ok (reused) |", "| constant:0.8 | ok |", "| table | ok (reused) |"})
    EXPECT_NE(md.find(row), std::string::npos) << row << "\n" << md;
  for (const char* png : {"comparison_profiles_z0.03m.png", "comparison_profiles_z0.05m.png"})
    EXPECT_TRUE(fs::exists(out / png)) << png;
  fs::remove_all(dir);
}

TEST(CfdCli, CompareRefusesABadRestitutionListByName) {
  const fs::path dir = cor::test::fresh_dir("cfd_cli_compare_bad");
  cor::write_file_atomic(dir / "tiny.json", sample_copy(0.004, 0.002).dump(2));
  for (const char* bad : {"constant:abc", "constant:1.5", "elastic", "constant:0.9,,table", "table,table"}) {
    EXPECT_EQ(run("cfd compare " + (dir / "tiny.json").string() + " --out " + (dir / "out").string() +
                      " --restitutions " + bad,
                  dir / "log.txt"),
              2)
        << bad;
    const std::string log = cor::read_text_file(dir / "log.txt");
    EXPECT_NE(log.find("--restitutions"), std::string::npos) << bad << ": " << log;
  }
  EXPECT_FALSE(fs::exists(dir / "out"));  // refused before anything ran
  fs::remove_all(dir);
}

}  // namespace

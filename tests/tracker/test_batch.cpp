// track-batch: a manifest of experiments into one dataset; failures reported by name while the rest go
// on; up-to-date experiments skipped; the HDF5 copy holds the same numbers as the CSV.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/tracker/batch.hpp"
#include "cor/tracker/synth.hpp"
#include "temp_path.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;

namespace {
// Per process: CTest runs the tests of this file in parallel processes.
fs::path root() { return cor::test::temp_path("batch"); }

void render(const fs::path& dir, double height_m, double cor) {
  SynthPhysics p;
  p.drop_height_m = height_m;
  p.cor = CorLaw::parse(std::to_string(cor));
  SynthCamera c;
  c.width = 128, c.height = 400, c.mm_per_px = 0.1, c.plate_rows = 30, c.format = "bmp";
  c.start_s = std::sqrt(2 * height_m / 9.81) - 0.012;
  c.frames = 100;
  render_drop_test(p, c, dir);
}

std::vector<double> read_h5_doubles(const fs::path& file, const std::string& name) {
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  hid_t s = H5Dget_space(d);
  std::vector<double> v(static_cast<size_t>(H5Sget_simple_extent_npoints(s)));
  H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s), H5Dclose(d), H5Fclose(f);
  return v;
}

class Batch : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(root());
    render(root() / "frames" / "low", 0.10, 0.85);
    render(root() / "frames" / "high", 0.40, 0.65);
    std::ofstream(root() / "manifest.csv") << "# test manifest\n"
                                              "source,particle,plate,diameter_mm,temperature_C,fps,mm_per_px\n"
                                              "frames/low,glass,steel,4,25,4000,0.1\n"
                                              "frames/missing,glass,steel,4,25,4000,0.1\n"
                                              "frames/high,glass,steel,4,100,4000,\n";
  }
};
}  // namespace

TEST_F(Batch, FailureIsNamedAndTheOthersComplete) {
  auto experiments = read_manifest(root() / "manifest.csv");
  ASSERT_EQ(experiments.size(), 3u);
  EXPECT_NEAR(experiments[2].temperature_K, 373.15, 1e-9);
  EXPECT_FALSE(experiments[2].mm_per_px.has_value());  // empty: the scale comes from the diameter
  BatchOptions options;
  auto result = run_batch(experiments, root() / "out", options);
  ASSERT_EQ(result.failed(), 1u);
  EXPECT_FALSE(result.outcomes[1].ok);
  EXPECT_NE(result.outcomes[1].error.find("missing"), std::string::npos) << result.outcomes[1].error;
  write_dataset_csv(result, root() / "out" / "dataset.csv");
  write_dataset_hdf5(result, root() / "out" / "dataset.h5");
  auto data = cor::read_csv(root() / "out" / "dataset.csv");
  ASSERT_EQ(data.size(), 2u);
  EXPECT_EQ(data.field(0, data.column("experiment")), "low");
  EXPECT_NEAR(data.number(0, data.column("cor")), 0.85, 0.005);
  EXPECT_NEAR(data.number(1, data.column("cor")), 0.65, 0.005);
  // Speeds of the second come from the diameter-implied scale (4 mm / measured px): within 1%.
  EXPECT_NEAR(data.number(1, data.column("v_impact_mps")), std::sqrt(2 * 9.81 * 0.4), 0.01 * 2.8);
  EXPECT_NEAR(data.number(1, data.column("temperature_K")), 373.15, 1e-9);
  auto h5_cor = read_h5_doubles(root() / "out" / "dataset.h5", "/dataset/cor");
  ASSERT_EQ(h5_cor.size(), 2u);
  EXPECT_DOUBLE_EQ(h5_cor[0], data.number(0, data.column("cor")));
  auto traj_y = read_h5_doubles(root() / "out" / "low" / "track.h5", "/trajectory/y_px");
  EXPECT_EQ(traj_y.size(), 100u);
}

TEST_F(Batch, RerunSkipsUpToDateAndRedoesChanged) {
  auto experiments = read_manifest(root() / "manifest.csv");
  experiments.erase(experiments.begin() + 1);
  BatchOptions options;
  run_batch(experiments, root() / "resume", options);
  auto again = run_batch(experiments, root() / "resume", options);
  EXPECT_TRUE(again.outcomes[0].skipped);
  EXPECT_TRUE(again.outcomes[1].skipped);
  EXPECT_NEAR(again.outcomes[0].bounces.at(0).cor, 0.85, 0.005);
  // A half-done experiment (no completion marker) is tracked again.
  fs::remove(root() / "resume" / "high" / ".done");
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  auto third = run_batch(experiments, root() / "resume", options);
  EXPECT_TRUE(third.outcomes[0].skipped);
  EXPECT_FALSE(third.outcomes[1].skipped);
  EXPECT_TRUE(third.outcomes[1].ok);
}

TEST(Manifest, ErrorsNameFileLineAndField) {
  fs::create_directories(root());
  auto write = [](const std::string& name, const std::string& text) {
    std::ofstream(root() / name) << text;
    return root() / name;
  };
  try {
    read_manifest(write("m1.csv", "source,particle,plate,diameter_mm,fps,mm_per_px\na,b,c,4,4000,0.1\n"));
    FAIL();
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("temperature_C"), std::string::npos) << e.what();
  }
  try {
    read_manifest(write("m2.csv", "source,particle,plate,diameter_mm,temperature_C,fps,mm_per_px\na,b,c,four,20,4000,0.1\n"));
    FAIL();
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("m2.csv:2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("diameter_mm"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_manifest(write("m3.csv", "source,particle,plate,diameter_mm,temperature_C,fps,mm_per_px\n"
                                             "a,b,c,4,20,-1,0.1\n")),
               cor::Error);
}

// The program's contract and its bad-input behaviour: `cor synth` then `cor track` through the shell,
// exit statuses (0 ok, 1 input/run failed, 2 bad command line) and messages that name the problem.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "cor/common/csv.hpp"
#include "cor/tracker/synth.hpp"
#include "temp_path.hpp"

namespace fs = std::filesystem;

namespace {
struct CliRun {
  int status;
  std::string output;
};

CliRun run_cor(const std::string& args) {
  fs::path log = cor::test::temp_path("cli.log");
  std::string cmd = std::string(COR_EXE) + " " + args + " > " + log.string() + " 2>&1";
  int raw = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, ss.str()};
}

// Per process: CTest runs the tests of this file in parallel processes.
fs::path dir(const std::string& name) {
  fs::path d = cor::test::temp_path("cli_" + name);
  fs::remove_all(d);
  return d;
}

const std::string small = " --width 160 --height 400 --mm-per-px 0.1 --plate-rows 40 --format bmp --quiet ";

// A drop rendered once for the tests that damage or reuse frames.
const fs::path& rendered_drop() {
  static const fs::path frames = [] {
    fs::path d = dir("drop");
    CliRun r = run_cor("synth --out " + d.string() + small + "--height-m 0.1 --cor 0.8 --frames 160");
    EXPECT_EQ(r.status, 0) << r.output;
    return d;
  }();
  return frames;
}
}  // namespace

TEST(Cli, SynthThenTrackHonoursTheContract) {
  fs::path out = dir("out");
  CliRun r = run_cor("track " + rendered_drop().string() + " --fps 4000 --mm-per-px 0.1 --out " + out.string() + " --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  auto bounces = cor::read_csv(out / "bounces.csv");
  for (const char* c : {"bounce", "t_impact_s", "v_impact_mps", "v_rebound_mps", "cor", "cor_std"})
    EXPECT_TRUE(bounces.has_column(c)) << c;
  ASSERT_EQ(bounces.size(), 1u);
  EXPECT_NEAR(bounces.number(0, bounces.column("cor")), 0.8, 0.005);
  EXPECT_NEAR(bounces.number(0, bounces.column("v_impact_mps")), std::sqrt(2 * 9.81 * 0.1), 0.005 * 1.4);
  auto traj = cor::read_csv(out / "trajectory.csv");
  for (const char* c : {"frame", "t_s", "x_px", "y_px"}) EXPECT_TRUE(traj.has_column(c)) << c;
  EXPECT_EQ(traj.size(), 160u);
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_GT(fs::file_size(out / "trajectory.png"), 1000u);
  EXPECT_NE(r.output.find("v_rebound_mps"), std::string::npos);  // the table on stdout
}

TEST(Cli, BadCommandLines) {
  EXPECT_EQ(run_cor("track " + rendered_drop().string() + " --fps 0 --out /tmp/x").status, 2);
  EXPECT_EQ(run_cor("track " + rendered_drop().string() + " --fps -5 --out /tmp/x").status, 2);
  EXPECT_EQ(run_cor("track " + rendered_drop().string() + " --fps 4000 --mode magic --out /tmp/x").status, 2);
  EXPECT_EQ(run_cor("frobnicate").status, 2);
  EXPECT_EQ(run_cor("--help").status, 0);
}

TEST(Cli, MissingOrEmptyFolder) {
  CliRun missing = run_cor("track /nonexistent/frames --fps 4000 --out " + dir("o1").string());
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.output.find("/nonexistent/frames"), std::string::npos) << missing.output;
  fs::path empty = dir("empty");
  fs::create_directories(empty);
  CliRun r = run_cor("track " + empty.string() + " --fps 4000 --out " + dir("o2").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("no frames"), std::string::npos) << r.output;
}

TEST(Cli, NoParticleAndNoBounce) {
  fs::path blank = dir("blank");
  ASSERT_EQ(run_cor("synth --out " + blank.string() + small + "--height-m 5 --frames 20 --start-s 0").status, 0);
  CliRun r = run_cor("track " + blank.string() + " --fps 4000 --out " + dir("o3").string() + " --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("no particle"), std::string::npos) << r.output;

  fs::path falling = dir("falling");  // enters and leaves the frames before reaching the plate
  ASSERT_EQ(run_cor("synth --out " + falling.string() + small + "--height-m 0.3 --frames 60").status, 0);
  CliRun f = run_cor("track " + falling.string() + " --fps 4000 --out " + dir("o4").string() + " --quiet");
  EXPECT_EQ(f.status, 1);
  EXPECT_NE(f.output.find("never bounces"), std::string::npos) << f.output;
}

TEST(Cli, DamagedFramesAreSkippedAndNamed) {
  fs::path frames = dir("damaged");
  fs::copy(rendered_drop(), frames);
  fs::resize_file(frames / "frame_00040.bmp", 100);                        // truncated
  cv::imwrite((frames / "frame_00050.bmp").string(), cv::Mat(10, 10, CV_8U));  // wrong size
  fs::remove(frames / "frame_00060.bmp");                                  // missing: a gap
  fs::path out = dir("o5");
  CliRun r = run_cor("track " + frames.string() + " --fps 4000 --mm-per-px 0.1 --out " + out.string() + " --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("frame_00040.bmp"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("frame_00050.bmp"), std::string::npos) << r.output;
  auto bounces = cor::read_csv(out / "bounces.csv");
  ASSERT_EQ(bounces.size(), 1u);
  EXPECT_NEAR(bounces.number(0, bounces.column("cor")), 0.8, 0.005);
  auto traj = cor::read_csv(out / "trajectory.csv");
  EXPECT_EQ(traj.size(), 159u);
  EXPECT_EQ(traj.field(60, traj.column("frame")), "61");  // frame numbers from names: 60 is missing
}

TEST(Cli, OutputsAreWrittenWholeOrNotAtAll) {
  fs::path out = dir("o6");
  run_cor("track " + rendered_drop().string() + " --fps 4000 --out " + out.string() + " --quiet");
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().rfind(".tmp.", 0), std::string::npos) << e.path();
}

TEST(Cli, BatchRefusesUnknownMaterialsByLine) {
  fs::path manifest = dir("manifest") / "m.csv";
  fs::create_directories(manifest.parent_path());
  std::ofstream(manifest) << "source,particle,plate,diameter_mm,temperature_C,fps,mm_per_px\n"
                          << rendered_drop().string() << ",glass,unobtainium,4,25,4000,0.1\n";
  CliRun r = run_cor("track-batch " + manifest.string() + " --out " + dir("o7").string() + " --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("m.csv:2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("unobtainium"), std::string::npos) << r.output;
}

TEST(Cli, BatchWritesTheDataset) {
  fs::path manifest = dir("manifest_ok") / "m.csv";
  fs::create_directories(manifest.parent_path());
  std::ofstream(manifest) << "experiment,source,particle,plate,diameter_mm,temperature_K,fps,mm_per_px\n"
                          << "drop," << rendered_drop().string() << ",glass,steel,4,298.15,4000,0.1\n";
  fs::path out = dir("o8");
  CliRun r = run_cor("track-batch " + manifest.string() + " --out " + out.string() + " --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  auto data = cor::read_csv(out / "dataset.csv");
  for (const char* c : {"experiment", "source", "particle", "plate", "diameter_mm", "temperature_K", "bounce",
                        "t_impact_s", "v_impact_mps", "v_rebound_mps", "cor", "cor_std", "flags"})
    EXPECT_TRUE(data.has_column(c)) << c;
  ASSERT_EQ(data.size(), 1u);
  EXPECT_NEAR(data.number(0, data.column("cor")), 0.8, 0.005);
  EXPECT_TRUE(fs::exists(out / "dataset.h5"));
  EXPECT_TRUE(fs::exists(out / "drop" / "track.h5"));
}

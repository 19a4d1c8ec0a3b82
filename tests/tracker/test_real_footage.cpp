// Real footage from ../shared/data/real (never copied into the repository): `cor track` as a new user
// runs it, with no option beyond the defaults.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <vector>

#include "cor/common/csv.hpp"
#include "shared_data.hpp"
#include "temp_path.hpp"

namespace fs = std::filesystem;

namespace {
struct CorRun {
  int status = 0;
  std::string log;
};

CorRun run_cor_track(const fs::path& source, const fs::path& out, const std::string& options) {
  const std::string command = std::string("\"") + COR_EXE + "\" track \"" + source.string() + "\" --out \"" +
                              out.string() + "\" --quiet " + options + " > \"" + (out / "log.txt").string() + "\" 2>&1";
  CorRun run;
  run.status = std::system(command.c_str());
  std::ifstream in(out / "log.txt");
  std::stringstream text;
  text << in.rdbuf();
  run.log = text.str();
  return run;
}
}  // namespace

// RedBall.mp4: a phone recording (29.97 fps, 1080x1920, colour) of a red ball dropped at about frame 1
// that bounces five times on a table seen from above, comes toward the camera, casts strong shadows on
// the wall and the table, rolls out of view at the right, and a hand comes into view at the end. The
// reference is shared/data/real/SOURCE.md and the issue: an independent colour-segmentation analysis of
// the same frames gives the COR of bounces 2 and 3 as about 0.71 and 0.73. The tolerance, 0.03, is that
// analysis's own spread (its two values differ by 0.02 for nearly equal bounces) plus what the phone's
// rolling shutter and the ball's motion in depth, which neither analysis models, can bias at 8-13 frames
// per flight.
TEST(RealFootage, RedBallPhoneRecordingGivesTheBouncesOfAnIndependentAnalysis) {
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  const fs::path out = cor::test::fresh_dir("redball");
  const CorRun run = run_cor_track(video, out, "");
  ASSERT_EQ(run.status, 0) << run.log;

  const auto bounces = cor::read_csv(out / "bounces.csv");
  ASSERT_GE(bounces.size(), 5u) << run.log;
  const size_t cor = bounces.column("cor"), cor_std = bounces.column("cor_std"), measured = bounces.column("measured");
  int measured_of_first_five = 0;
  for (size_t b = 0; b < 5; ++b) measured_of_first_five += bounces.field(b, measured) == "1";
  EXPECT_GE(measured_of_first_five, 4) << run.log;
  ASSERT_EQ(bounces.field(1, measured), "1") << run.log;
  ASSERT_EQ(bounces.field(2, measured), "1") << run.log;
  EXPECT_NEAR(bounces.number(1, cor), 0.71, 0.03) << run.log;
  EXPECT_NEAR(bounces.number(2, cor), 0.73, 0.03) << run.log;
  for (size_t b : {1u, 2u}) {
    const double s = bounces.number(b, cor_std);
    EXPECT_GT(s, 0) << run.log;
    EXPECT_LT(s, 0.05) << run.log;  // a useful measurement, yet no claim finer than the frames allow
  }

  // The ball rolls out of view and a hand comes in: the last frames are after the end of the motion,
  // and nothing there is measured as a bounce.
  const auto trajectory = cor::read_csv(out / "trajectory.csv");
  const size_t phase = trajectory.column("phase");
  EXPECT_EQ(trajectory.field(trajectory.size() - 1, phase), "after_end") << run.log;
  EXPECT_EQ(trajectory.field(10, phase), "flight") << run.log;
  const size_t t_impact = bounces.column("t_impact_s");
  std::ifstream summary_file(out / "summary.json");
  const auto summary = nlohmann::json::parse(summary_file);
  ASSERT_TRUE(summary["end_frame"].is_number()) << run.log;
  const double end_t = summary["end_frame"].get<double>() / summary["fps"].get<double>();
  for (size_t b = 0; b < bounces.size(); ++b) EXPECT_LE(bounces.number(b, t_impact), end_t + 1e-9) << run.log;
  // Colour frames: the ball's colour, not the grey levels in which its shadows are as dark as it.
  EXPECT_EQ(summary["settings"]["channel"].get<std::string>().rfind("colour", 0), 0u) << run.log;
}

namespace {
// RedBall.mp4's frames, edited by `edit`, re-encoded (MPEG-4 part 2, OpenCV's writer) at its frame rate
// divided by `rate_divisor` (for a copy that keeps every n-th frame).
using Frames = std::vector<cv::Mat>;
fs::path rewritten_redball(const fs::path& video, const fs::path& out, const std::function<void(Frames&)>& edit,
                           double rate_divisor = 1) {
  cv::VideoCapture in(video.string());
  const double fps = in.get(cv::CAP_PROP_FPS);
  Frames frames;
  for (cv::Mat frame; in.read(frame);) frames.push_back(frame.clone());
  edit(frames);
  cv::VideoWriter writer(out.string(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps / rate_divisor, frames.at(0).size(), true);
  for (const cv::Mat& f : frames) writer.write(f);
  return out;
}

void expect_bounces_2_and_3_of_the_independent_analysis(const fs::path& video, const fs::path& out) {
  fs::create_directories(out);
  const CorRun run = run_cor_track(video, out, "");
  ASSERT_EQ(run.status, 0) << run.log;
  const auto bounces = cor::read_csv(out / "bounces.csv");
  ASSERT_GE(bounces.size(), 3u) << run.log;
  const size_t cor = bounces.column("cor"), measured = bounces.column("measured");
  // Which bounce is the 2nd: the one nearest its time in the original recording (0.689 s).
  const size_t t_impact = bounces.column("t_impact_s");
  size_t second = 0;
  for (size_t b = 0; b < bounces.size(); ++b)
    if (std::abs(bounces.number(b, t_impact) - 0.689) < std::abs(bounces.number(second, t_impact) - 0.689)) second = b;
  ASSERT_LT(second + 1, bounces.size()) << run.log;
  ASSERT_NEAR(bounces.number(second, t_impact), 0.689, 0.02) << run.log;
  ASSERT_EQ(bounces.field(second + 1, measured), "1") << run.log;
  EXPECT_NEAR(bounces.number(second + 1, cor), 0.73, 0.03) << run.log;
  if (bounces.field(second, measured) == "1") {
    EXPECT_NEAR(bounces.number(second, cor), 0.71, 0.03) << run.log;
  }
}

// A copy of RedBall.mp4 made by `edit` (see rewritten_redball) gives bounces 2 and 3 of the independent
// analysis.
void expect_copy_gives_the_same_bounces(const std::string& name, const std::function<void(Frames&)>& edit,
                                        double rate_divisor = 1) {
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  const fs::path out = cor::test::fresh_dir("redball_" + name);
  expect_bounces_2_and_3_of_the_independent_analysis(rewritten_redball(video, out / (name + ".mp4"), edit, rate_divisor),
                                                     out / "track");
}
}  // namespace

// The same real recording as other cameras would give it, with the reference and tolerance of the test
// above (bounce 2 may be refused as a poor fit: its fastest frames are the most blurred; bounce 3 must
// be measured). Underexposed to 45% (a phone in a dim room): the ball's colour contrast halves and the
// frames near the contacts hold the ball's shadow as a second blob.
TEST(RealFootage, RedBallUnderexposedGivesTheSameBounces) {
  expect_copy_gives_the_same_bounces("dark", [](Frames& frames) {
    for (cv::Mat& f : frames) f.convertTo(f, -1, 0.45);
  });
}

// Cropped to a landscape view of the lower rows (1080 x 1080 from row 700): the ball enters the view in
// flight, at 9 px per ms, and the first frames show only a change of the scene's colour balance.
TEST(RealFootage, RedBallEnteringTheViewInFlightGivesTheSameBounces) {
  expect_copy_gives_the_same_bounces("crop", [](Frames& frames) {
    for (cv::Mat& f : frames) f = f.rowRange(700, 1780).clone();
  });
}

// The recording goes on for 2 s after the motion (60 copies of its last frame, in which a person's shadow
// has come into view at the top): the still shadow is not the track.
TEST(RealFootage, RedBallRecordingThatGoesOnAfterTheMotionGivesTheSameBounces) {
  expect_copy_gives_the_same_bounces("longer", [](Frames& frames) {
    const cv::Mat last = frames.back();
    frames.insert(frames.end(), 60, last);
  });
}

// Every second frame (15 fps: 3-7 frames a flight).
TEST(RealFootage, RedBallAtHalfTheFrameRateGivesTheSameBounces) {
  expect_copy_gives_the_same_bounces("15fps", [](Frames& frames) {
    Frames kept;
    for (size_t i = 0; i < frames.size(); i += 2) kept.push_back(frames[i]);
    frames = kept;
  }, 2);
}

// Stored sideways, as a phone on its side or a camera mounted on its side gives it when the file holds
// no rotation (the rotation flag of a phone's MP4 is applied by the decoder): the ball falls toward the
// image's right. The tracker finds the fall's direction and turns the frames back.
TEST(RealFootage, RedBallFromACameraOnItsSideGivesTheSameBounces) {
  expect_copy_gives_the_same_bounces("side", [](Frames& frames) {
    for (cv::Mat& f : frames) cv::rotate(f.clone(), f, cv::ROTATE_90_COUNTERCLOCKWISE);
  });
}

// In grey levels only (a monochrome camera) the ball's shadows on the wall and the table are as dark as
// the ball and merge with it near the table: the contacts are misplaced (a known limit of grey-level
// tracking with strong shadows, see docs/tracker_robustness.md). What must not happen is a COR above 1
// reported as a measurement.
TEST(RealFootage, RedBallInGreyLevelsReportsNoImpossibleCor) {
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  const fs::path out = cor::test::fresh_dir("redball_grey");
  const fs::path grey = rewritten_redball(video, out / "grey.mp4", [](Frames& frames) {
    for (cv::Mat& f : frames) {
      cv::Mat g;
      cv::cvtColor(f, g, cv::COLOR_BGR2GRAY);
      cv::cvtColor(g, f, cv::COLOR_GRAY2BGR);
    }
  });
  fs::create_directories(out / "track");
  const CorRun run = run_cor_track(grey, out / "track", "");
  const auto bounces = cor::read_csv(out / "track" / "bounces.csv");
  const size_t cor = bounces.column("cor"), measured = bounces.column("measured");
  for (size_t b = 0; b < bounces.size(); ++b) {
    if (bounces.field(b, measured) == "1") {
      EXPECT_LE(bounces.number(b, cor), 1.0) << run.log;
    }
  }
}

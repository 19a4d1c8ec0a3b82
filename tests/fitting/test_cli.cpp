// `cor eval` and `cor fit` as a user runs them: output contract, exit statuses, messages.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"
#include "temp_path.hpp"

namespace fs = std::filesystem;

namespace {

struct CommandRun {
  int status;
  std::string out, err;
};

CommandRun run(const std::string& args) {
  const fs::path err_file = cor::test::temp_path("fitting_cli.err");
  const std::string command = std::string(COR_EXE) + " " + args + " 2>" + err_file.string();
  CommandRun r{};
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) r.out.append(buf.data(), n);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = cor::read_text_file(err_file);
  return r;
}

}  // namespace

TEST(CorEval, CsvOnStdoutBandOnStderr) {
  const CommandRun r = run("eval --E-star 57.5126 --v 1.4,3.0");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto lines = cor::split(r.out, '\n');
  ASSERT_GE(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("v_mps,e", 0), 0u);
  // e0(1.4) = 0.927836 and e0(3.0) = 0.815169 by hand (test_law.cpp), within the clamp.
  EXPECT_NEAR(cor::parse_double(cor::split(lines[1], ',')[1], "e"), 0.927836, 1e-5);
  EXPECT_NEAR(cor::parse_double(cor::split(lines[2], ',')[1], "e"), 0.815169, 1e-5);
  EXPECT_NE(r.err.find("band 2"), std::string::npos);
}

TEST(CorEval, PairTemperatureAndThornton) {
  const CommandRun r = run("eval --pair glass:steel --v 3.0 --temperature-K 473.15 --model both --diameter-mm 3");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("v_mps,e,e0,temperature_factor,band,e_thornton"), std::string::npos);
  EXPECT_NE(r.err.find("temperature factor of 'glass'"), std::string::npos);
  EXPECT_NE(r.err.find("Thornton v_Y"), std::string::npos);
}

TEST(CorEval, WarningsAndStrictRefusal) {
  const CommandRun warn = run("eval --pair polypropylene:acrylic --v 2");
  EXPECT_EQ(warn.status, 0);
  EXPECT_NE(warn.err.find("outside every band"), std::string::npos);
  const CommandRun strict = run("eval --pair polypropylene:acrylic --v 2 --strict");
  EXPECT_EQ(strict.status, 1);
  EXPECT_NE(strict.err.find("strict mode refuses"), std::string::npos);
}

TEST(CorEval, BadCommandLinesAndFiles) {
  EXPECT_EQ(run("eval --v 1").status, 2);                        // neither --E-star nor --pair
  EXPECT_EQ(run("eval --E-star 5 --pair a:b --v 1").status, 2);  // both
  EXPECT_EQ(run("eval --E-star 5 --v 1 --temperature-K 400").status, 2);
  const CommandRun unknown = run("eval --pair glass:unobtainium --v 1");
  EXPECT_EQ(unknown.status, 1);
  EXPECT_NE(unknown.err.find("unknown material 'unobtainium'"), std::string::npos);
  const fs::path bad = cor::test::temp_path("fitting_bad_table.json");
  cor::write_file_atomic(bad, "{\"bands\": 3}");
  const CommandRun malformed = run("eval --table " + bad.string() + " --E-star 5 --v 1");
  EXPECT_EQ(malformed.status, 1);
  EXPECT_NE(malformed.err.find("bands: expected an array"), std::string::npos);
  EXPECT_EQ(run("eval --E-star 5 --v -1").status, 1);
}

TEST(CorFit, SampleDatasetWritesTheTableAndRefusesNarrowPairs) {
  const fs::path out = cor::test::temp_path("fitting_cli_fit");
  fs::remove_all(out);
  const CommandRun r = run("fit data_samples/fitting/synthetic_dataset.csv --out " + out.string() + " --bootstrap 50 --no-plots");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "table.json"));
  EXPECT_TRUE(fs::exists(out / "fit.h5"));
  EXPECT_NE(r.out.find("refused: speed range too narrow"), std::string::npos);
  EXPECT_NE(r.out.find("Thornton RMSE"), std::string::npos);
  // The fitted table is a table cor eval reads.
  EXPECT_EQ(run("eval --table " + (out / "table.json").string() + " --E-star 57.5 --v 2").status, 0);
}

TEST(CorFit, BadInputExitsNonZeroWithAMessage) {
  EXPECT_EQ(run("fit data_samples/fitting/synthetic_dataset.csv").status, 2);  // no --out
  const CommandRun missing = run("fit /nonexistent/dataset.csv --out /tmp/cor_x");
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.err.find("dataset.csv"), std::string::npos);
  EXPECT_EQ(run("fit data_samples/fitting/synthetic_dataset.csv --out /tmp/cor_x --loss wobbly").status, 2);
}

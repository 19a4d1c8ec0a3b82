// The coefficient table's JSON: round trip, and malformed files refused with a message naming the part.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/fitting/table.hpp"
#include "temp_path.hpp"

using namespace cor::fitting;
namespace fs = std::filesystem;

namespace {

fs::path scratch_dir(const std::string& name) { return cor::test::fresh_dir("fitting_" + name); }

std::string error_of(const std::string& json_text) {
  try {
    CoefficientTable::from_json(nlohmann::json::parse(json_text), "t.json");
  } catch (const cor::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(TableJson, RoundTripKeepsEveryNumber) {
  CoefficientTable t = CoefficientTable::thesis_default();
  t.e_min = 0.1;
  t.bands[2].fitted_E_star_GPa = Range{63.39, 113.19};
  const fs::path path = scratch_dir("roundtrip") / "table.json";
  t.save_json(path);
  const CoefficientTable back = CoefficientTable::load_json(path);
  ASSERT_EQ(back.bands.size(), 4u);
  for (size_t b = 0; b < 4; ++b) {
    for (size_t k = 0; k < 10; ++k)
      if (k != 1) {
        EXPECT_EQ(back.bands[b].C[k], t.bands[b].C[k]) << "band " << b << " C" << k + 1;
      }
    EXPECT_EQ(back.bands[b].E_star_lo_GPa, t.bands[b].E_star_lo_GPa);
    EXPECT_EQ(back.bands[b].E_star_hi_GPa, t.bands[b].E_star_hi_GPa);
  }
  EXPECT_TRUE(std::isnan(back.bands[0].C[1]));
  ASSERT_TRUE(back.bands[2].fitted_E_star_GPa.has_value());
  EXPECT_EQ(back.bands[2].fitted_E_star_GPa->hi, 113.19);
  EXPECT_EQ(back.e_min, 0.1);
  ASSERT_EQ(back.temperature.size(), 2u);
  EXPECT_EQ(back.temperature[1].material, "polypropylene");
  EXPECT_EQ(back.temperature[1].A1, 0.034);
  EXPECT_EQ(back.to_json()["units"]["E_star"], "GPa");
}

TEST(TableJson, MalformedFilesAreRefusedWithTheReason) {
  EXPECT_NE(error_of("[1,2]").find("expected a JSON object"), std::string::npos);
  EXPECT_NE(error_of("{}").find("missing \"bands\""), std::string::npos);
  const std::string band = R"("E_star_lo_GPa":1,"E_star_hi_GPa":2,"C1":1,"C3":1,"C4":1,"C5":0,"C6":1,"C7":0.5,"C8":1,"C9":0,"C10":0)";
  EXPECT_EQ(error_of("{\"bands\":[{" + band + "}]}"), "");
  EXPECT_NE(error_of(R"({"bands":[{"E_star_lo_GPa":1}]})").find("bands[0]: missing \"E_star_hi_GPa\""),
            std::string::npos);
  EXPECT_NE(error_of(R"({"bands":[{"E_star_lo_GPa":1,"E_star_hi_GPa":2,"C1":"x"}]})").find("C1: expected a number"),
            std::string::npos);
  std::string negative_c3 = band;
  negative_c3.replace(negative_c3.find("\"C3\":1"), 6, "\"C3\":-1");
  EXPECT_NE(error_of("{\"bands\":[{" + negative_c3 + "}]}").find("C3 must be > 0"), std::string::npos);
  EXPECT_NE(error_of("{\"bands\":[{" + band + "},{" + band + "}]}").find("overlaps"), std::string::npos);
  EXPECT_NE(error_of("{\"e_max\":1.5,\"bands\":[{" + band + "}]}").find("e_max"), std::string::npos);
}

TEST(TableJson, NotJsonAndMissingFileAreErrors) {
  const fs::path dir = scratch_dir("malformed");
  cor::write_file_atomic(dir / "broken.json", "{\"bands\": [");
  EXPECT_THROW(CoefficientTable::load_json(dir / "broken.json"), cor::Error);
  EXPECT_THROW(CoefficientTable::load_json(dir / "absent.json"), cor::Error);
}

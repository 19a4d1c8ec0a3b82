// The exporters round-trip: what table.json, the CSVs and fit.h5 hold reads back to the fitted table.
#include <gtest/gtest.h>

#include <filesystem>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/fitting/export.hpp"
#include "fit_test_data.hpp"
#include "temp_path.hpp"

using namespace cor::fitting;
namespace fs = std::filesystem;

namespace {

FitResult small_fit() {
  RestitutionLaw truth{fit_test::unclamped_thesis()};
  MaterialDatabase db = MaterialDatabase::bundled();
  static const Dataset data = parse_dataset(
      fit_test::draw_dataset({{"glass", "steel", 57.5, 0.5, 5.5, {303.15, 443.15, 583.15}}, {"s", "t", 40.0, 0.5, 5.5, {}}}, truth,
                             0.01, 8, 2, 11),
      "export.csv", db);
  FitOptions o;
  o.bootstrap = 10;
  o.refit_bands = true;  // band 2 refitted on these two pairs (glass/glass and glass/s7_steel are not in them)
  return fit_dataset(data, CoefficientTable::thesis_default(), db, o);
}

void expect_same_numbers(const CoefficientTable& a, const CoefficientTable& b) {
  ASSERT_EQ(a.bands.size(), b.bands.size());
  for (size_t k = 0; k < a.bands.size(); ++k) {
    EXPECT_EQ(a.bands[k].E_star_lo_GPa, b.bands[k].E_star_lo_GPa);
    EXPECT_EQ(a.bands[k].E_star_hi_GPa, b.bands[k].E_star_hi_GPa);
    for (int c : {1, 3, 4, 5, 6, 7, 8, 9, 10}) EXPECT_EQ(a.bands[k].c(c), b.bands[k].c(c)) << "band " << k << " C" << c;
  }
  ASSERT_EQ(a.temperature.size(), b.temperature.size());
  for (size_t m = 0; m < a.temperature.size(); ++m) {
    EXPECT_EQ(a.temperature[m].material, b.temperature[m].material);
    EXPECT_EQ(a.temperature[m].A1, b.temperature[m].A1);
    EXPECT_EQ(a.temperature[m].A2, b.temperature[m].A2);
    EXPECT_EQ(a.temperature[m].T_melt_K, b.temperature[m].T_melt_K);
  }
}

}  // namespace

TEST(Export, JsonCsvAndHdf5RoundTrip) {
  const FitResult fit = small_fit();
  const fs::path dir = cor::test::temp_path("fitting_export");
  fs::remove_all(dir);
  write_fit_outputs(fit, dir, true);
  const CoefficientTable json = CoefficientTable::load_json(dir / "table.json");
  expect_same_numbers(fit.table, json);
  EXPECT_EQ(json.e_max, fit.table.e_max);
  EXPECT_EQ(json.bands[1].fit["fitted"], true);
  EXPECT_TRUE(json.bands[1].fitted_v_mps.has_value());
  EXPECT_EQ(json.metadata["rows_used"], fit.points.size());
  // The pairs and the bootstrap replicates read back too (JSON numbers are shortest round-trip texts).
  ASSERT_EQ(json.pairs.size(), fit.table.pairs.size());
  ASSERT_TRUE(json.replicates.has_value());
  EXPECT_EQ(json.replicate_count(), fit.table.replicate_count());
  ASSERT_GT(json.replicate_count(), 0u);
  expect_same_numbers(fit.table.replicate(0), json.replicate(0));
  // CSV: format_double writes the shortest text that reads back to the same double.
  expect_same_numbers(fit.table, table_from_csv(cor::read_text_file(dir / "table_6_2.csv"), cor::read_text_file(dir / "table_6_3.csv")));
  const CoefficientTable h5 = read_table_hdf5(dir / "fit.h5");
  expect_same_numbers(fit.table, h5);
  EXPECT_EQ(h5.e_min, fit.table.e_min);
  for (const char* name : {"coefficients.csv", "pairs.csv", "residuals.csv", "band_2.png", "temperature.png"})
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  EXPECT_FALSE(fs::exists(dir / "band_1.png"));  // no data in band 1: no plot
}

TEST(Export, Table62CsvHasTheThesisColumns) {
  const std::string csv = table_6_2_csv(CoefficientTable::thesis_default());
  EXPECT_NE(csv.find("band,E_star_lo_GPa,E_star_hi_GPa,C1,C3,C4,C5,C6,C7,C8,C9,C10\n1,1.21,21.07,1,0.722,1.722,0.077,0.127,0.898,0.402,0.112,0.047\n"),
            std::string::npos);
  EXPECT_NE(table_6_3_csv(CoefficientTable::thesis_default()).find("glass,1073,0.073,0.91"), std::string::npos);
}

TEST(Export, UnreadableHdf5IsAnError) {
  const fs::path path = cor::test::temp_path("fitting_not.h5");
  cor::write_file_atomic(path, "not hdf5");
  EXPECT_THROW(read_table_hdf5(path), cor::Error);
}

#pragma once
// What `cor fit` writes (layouts in docs/fitting.md), each file atomically:
//   table.json            the coefficient table (the DEM's input) with fit statistics and provenance
//   table_6_2.csv         bands in the columns of Table 6.2;  table_6_3.csv  A1/A2 in those of Table 6.3
//   coefficients.csv      every estimate with standard error, bootstrap interval, fixed or not and why
//   pairs.csv             per pair (and temperature): own logistic fit or the reason it was refused,
//                         the band law's and Thornton's goodness, leave-one-pair-out RMSE
//   residuals.csv         per row: observed, fitted law, Thornton, residual
//   fit.h5                all of the above as HDF5
//   band_<k>.png, temperature.png
#include <filesystem>
#include <string>

#include "cor/fitting/fit.hpp"

namespace cor::fitting {

void write_fit_outputs(const FitResult& result, const std::filesystem::path& dir, bool plots = true);

std::string table_6_2_csv(const CoefficientTable& table);
std::string table_6_3_csv(const CoefficientTable& table);
// Reads the two CSVs back (e_min/e_max defaults, no fit statistics): the CSV round trip.
CoefficientTable table_from_csv(const std::string& bands_csv, const std::string& temperature_csv);

void write_fit_hdf5(const FitResult& result, const std::filesystem::path& path);
// The coefficient table from fit.h5's /bands and /temperature groups (numbers only).
CoefficientTable read_table_hdf5(const std::filesystem::path& path);

void write_fit_plots(const FitResult& result, const std::filesystem::path& dir);

// The table printed on stdout after a fit.
std::string fit_summary(const FitResult& result, const Dataset& data);

}  // namespace cor::fitting

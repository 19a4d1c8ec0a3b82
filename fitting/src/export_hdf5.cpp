// fit.h5 through the HDF5 C API; the layout is in docs/fitting.md. Read by h5py/MATLAB as plain arrays.
#include <hdf5.h>

#include <cmath>
#include <map>

#include "cor/common/error.hpp"
#include "cor/common/hdf5.hpp"
#include "cor/common/files.hpp"
#include "cor/fitting/export.hpp"

namespace cor::fitting {

namespace {

using namespace cor::h5;

const Estimate* find_estimate(const std::vector<Estimate>& estimates, const std::string& name) {
  for (const auto& e : estimates)
    if (e.name == name) return &e;
  return nullptr;
}

void write_bands(hid_t file, const FitResult& r) {
  Handle g = group(file, "bands");
  std::vector<double> lo, hi, C, se, ci_lo, ci_hi, rmse, r2, cv;
  std::vector<int> fitted;
  for (size_t k = 0; k < r.table.bands.size(); ++k) {
    const Band& b = r.table.bands[k];
    lo.push_back(b.E_star_lo_GPa), hi.push_back(b.E_star_hi_GPa);
    const BandReport* report = k < r.bands.size() ? &r.bands[k] : nullptr;
    for (int c = 1; c <= 10; ++c) {
      C.push_back(b.c(c));
      const Estimate* e = report ? find_estimate(report->coefficients, coefficient_name(c)) : nullptr;
      se.push_back(e ? e->standard_error : NAN), ci_lo.push_back(e ? e->ci_lo : NAN), ci_hi.push_back(e ? e->ci_hi : NAN);
    }
    fitted.push_back(report && report->status == "fitted");
    rmse.push_back(report ? report->fit.rmse : NAN), r2.push_back(report ? report->fit.r2 : NAN), cv.push_back(report ? report->cv_rmse : NAN);
  }
  write_doubles(g, "E_star_lo_GPa", lo), write_doubles(g, "E_star_hi_GPa", hi);
  write_doubles(g, "C", C, 10), write_doubles(g, "C_standard_error", se, 10);
  write_doubles(g, "C_ci95_lo", ci_lo, 10), write_doubles(g, "C_ci95_hi", ci_hi, 10);
  write_ints(g, "fitted", fitted);
  write_doubles(g, "rmse", rmse), write_doubles(g, "r2", r2), write_doubles(g, "cv_rmse", cv);
}

void write_temperature(hid_t file, const FitResult& r) {
  Handle g = group(file, "temperature");
  std::vector<std::string> material;
  std::vector<double> T_melt, A1, A2, A1_se, A2_se;
  for (const auto& f : r.table.temperature) {
    material.push_back(f.material), T_melt.push_back(f.T_melt_K), A1.push_back(f.A1), A2.push_back(f.A2);
    double s1 = NAN, s2 = NAN;
    for (const auto& t : r.temperature)
      if (t.material == f.material && t.status == "fitted") s1 = t.coefficients[0].standard_error, s2 = t.coefficients[1].standard_error;
    A1_se.push_back(s1), A2_se.push_back(s2);
  }
  write_strings(g, "material", material);
  write_doubles(g, "T_melt_K", T_melt), write_doubles(g, "A1", A1), write_doubles(g, "A2", A2);
  write_doubles(g, "A1_standard_error", A1_se), write_doubles(g, "A2_standard_error", A2_se);
}

void write_pairs(hid_t file, const FitResult& r) {
  Handle g = group(file, "pairs");
  std::vector<std::string> particle, plate, status;
  std::vector<double> E, T, law, thornton, cv;
  std::vector<int> band, n;
  for (const auto& p : r.pairs) {
    particle.push_back(p.particle), plate.push_back(p.plate), status.push_back(p.fitted ? "fitted" : p.refusal);
    E.push_back(p.E_star_GPa), T.push_back(p.temperature_K.value_or(NAN));
    law.push_back(p.band_law.rmse), thornton.push_back(p.thornton.rmse), cv.push_back(p.cv_rmse);
    band.push_back(p.band + 1), n.push_back(static_cast<int>(p.n));
  }
  write_strings(g, "particle", particle), write_strings(g, "plate", plate), write_strings(g, "pair_fit", status);
  write_doubles(g, "E_star_GPa", E), write_doubles(g, "temperature_K", T);
  write_ints(g, "band", band), write_ints(g, "n", n);
  write_doubles(g, "law_rmse", law), write_doubles(g, "thornton_rmse", thornton), write_doubles(g, "cv_rmse", cv);
}

void write_points(hid_t file, const FitResult& r) {
  Handle g = group(file, "points");
  std::map<std::string, std::vector<double>> columns;
  std::vector<std::string> particle, plate;
  std::vector<int> band;
  for (const auto& p : r.points) {
    const Observation& o = *p.row;
    particle.push_back(o.particle), plate.push_back(o.plate), band.push_back(p.band + 1);
    columns["E_star_GPa"].push_back(o.E_star_GPa);
    columns["temperature_K"].push_back(o.temperature_K.value_or(NAN));
    columns["v_impact_mps"].push_back(o.v_impact_mps);
    columns["cor"].push_back(o.cor);
    columns["cor_std"].push_back(o.cor_std);
    columns["e_law"].push_back(p.e_model);
    columns["e_thornton"].push_back(p.e_thornton);
  }
  write_strings(g, "particle", particle), write_strings(g, "plate", plate), write_ints(g, "band", band);
  for (const auto& [name, values] : columns) write_doubles(g, name, values);
}

std::vector<double> read_doubles(hid_t parent, const std::string& name) {
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "open " + name);
  Handle space(H5Dget_space(set), H5Sclose, "get space of " + name);
  const hssize_t count = H5Sget_simple_extent_npoints(space);
  std::vector<double> out(static_cast<size_t>(std::max<hssize_t>(count, 0)));
  check(H5Dread(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "read " + name);
  return out;
}

std::vector<std::string> read_strings(hid_t parent, const std::string& name) {
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "open " + name);
  Handle space(H5Dget_space(set), H5Sclose, "get space of " + name);
  std::vector<char*> raw(static_cast<size_t>(std::max<hssize_t>(H5Sget_simple_extent_npoints(space), 0)));
  Handle type = string_type();
  check(H5Dread(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()), "read " + name);
  std::vector<std::string> out(raw.begin(), raw.end());
  check(H5Dvlen_reclaim(type, space, H5P_DEFAULT, raw.data()), "free " + name);
  return out;
}

double read_double_attribute(hid_t object, const std::string& name) {
  Handle attr(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "open attribute " + name);
  double value = 0;
  check(H5Aread(attr, H5T_NATIVE_DOUBLE, &value), "read attribute " + name);
  return value;
}

}  // namespace

void write_fit_hdf5(const FitResult& r, const std::filesystem::path& path) {
  cor::h5::write_file(path, [&](hid_t file) {
    write_provenance(file, "cor.fit");
    write_string_attribute(file, "dataset", r.table.metadata.value("dataset", ""));
    write_string_attribute(file, "units", "E* GPa, v m/s, T K");
    write_double_attribute(file, "e_min", r.table.e_min);
    write_double_attribute(file, "e_max", r.table.e_max);
    write_strings(file, "table_json", {r.table.to_json().dump(2)});
    write_bands(file, r);
    write_temperature(file, r);
    write_pairs(file, r);
    write_points(file, r);
  });
}

CoefficientTable read_table_hdf5(const std::filesystem::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become cor::Error, not a dump on stderr
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "open " + path.string());
  CoefficientTable t;
  t.e_min = read_double_attribute(file, "e_min");
  t.e_max = read_double_attribute(file, "e_max");
  Handle bands(H5Gopen2(file, "bands", H5P_DEFAULT), H5Gclose, "open /bands");
  const auto lo = read_doubles(bands, "E_star_lo_GPa"), hi = read_doubles(bands, "E_star_hi_GPa"), C = read_doubles(bands, "C");
  if (C.size() != 10 * lo.size() || hi.size() != lo.size()) throw Error(path.string() + ": /bands sizes disagree");
  for (size_t k = 0; k < lo.size(); ++k) {
    Band b;
    b.E_star_lo_GPa = lo[k], b.E_star_hi_GPa = hi[k];
    std::copy(C.begin() + static_cast<long>(10 * k), C.begin() + static_cast<long>(10 * k + 10), b.C.begin());
    t.bands.push_back(b);
  }
  Handle temps(H5Gopen2(file, "temperature", H5P_DEFAULT), H5Gclose, "open /temperature");
  const auto material = read_strings(temps, "material");
  const auto T_melt = read_doubles(temps, "T_melt_K"), A1 = read_doubles(temps, "A1"), A2 = read_doubles(temps, "A2");
  for (size_t m = 0; m < material.size(); ++m) t.temperature.push_back({material[m], T_melt[m], A1[m], A2[m], std::nullopt, {}});
  t.validate(path.string());
  return t;
}

}  // namespace cor::fitting

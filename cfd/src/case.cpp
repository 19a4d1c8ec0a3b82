#include "cor/cfd/case.hpp"

#include <cmath>
#include <set>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"

namespace cor::cfd {

namespace {

using nlohmann::json;

void refuse_unknown(const json& j, const std::string& where, const std::set<std::string>& known) {
  if (!j.is_object()) throw Error(where + " must be an object");
  for (const auto& item : j.items())
    if (!known.count(item.key())) throw Error(where + "." + item.key() + ": unknown key");
}

double number(const json& j, const std::string& where, const std::string& key, std::optional<double> fallback = {}) {
  if (!j.contains(key)) {
    if (fallback) return *fallback;
    throw Error(where + "." + key + ": missing");
  }
  if (!j.at(key).is_number() || !std::isfinite(j.at(key).get<double>())) throw Error(where + "." + key + " must be a number");
  return j.at(key).get<double>();
}

double positive(const json& j, const std::string& where, const std::string& key, std::optional<double> fallback = {}) {
  const double v = number(j, where, key, fallback);
  if (!(v > 0)) throw Error(where + "." + key + " must be > 0, got " + format_double(v));
  return v;
}

// "constant:0.9" or "table" -> the DEM case's restitution section, keeping its low-speed rule.
void override_restitution(json& dem, const std::string& spec) {
  json r = dem.contains("restitution") ? dem["restitution"] : json::object();
  for (const char* key : {"kind", "e", "table", "materials_file"}) r.erase(key);
  if (spec == "table") {
    r["kind"] = "table";
  } else if (spec.rfind("constant:", 0) == 0) {
    r["kind"] = "constant";
    r["e"] = parse_double(spec.substr(9), "--restitution");
  } else {
    throw UsageError("--restitution must be constant:E or table, got '" + spec + "'");
  }
  dem["restitution"] = r;
}

void read_gas(const json& j, CfdCase& c) {
  refuse_unknown(j, "gas", {"temperature_K", "viscosity_Pa_s", "pressure_Pa", "drag", "background_velocity_m_s",
                            "spout", "side_walls", "pressure_tolerance", "convection", "max_courant",
                            "momentum_tolerance"});
  c.gas.temperature_K = positive(j, "gas", "temperature_K", c.gas.temperature_K);
  c.gas.viscosity_Pa_s = positive(j, "gas", "viscosity_Pa_s", c.gas.viscosity_Pa_s);
  c.gas.pressure_Pa = positive(j, "gas", "pressure_Pa", c.gas.pressure_Pa);
  c.drag = j.value("drag", c.drag);
  c.solver.pressure_tolerance = positive(j, "gas", "pressure_tolerance", c.solver.pressure_tolerance);
  if (!(c.solver.pressure_tolerance < 1e-3))
    throw Error("gas.pressure_tolerance must be < 1e-3 (a relative residual), got " + format_double(c.solver.pressure_tolerance));
  const std::string convection = j.value("convection", std::string("explicit"));
  if (convection != "explicit" && convection != "implicit")
    throw Error("gas.convection must be \"explicit\" or \"implicit\", got \"" + convection + "\"");
  c.solver.convection = convection == "implicit" ? Convection::implicit_upwind : Convection::explicit_upwind;
  c.solver.max_courant = positive(j, "gas", "max_courant", c.solver.max_courant);
  c.solver.momentum_tolerance = positive(j, "gas", "momentum_tolerance", c.solver.momentum_tolerance);
  c.solver.validate();  // the Courant ceiling depends on the predictor
  c.boundaries.background_velocity_m_s = number(j, "gas", "background_velocity_m_s", 0.0);
  const std::string walls = j.value("side_walls", std::string("no_slip"));
  if (walls != "no_slip" && walls != "free_slip") throw Error("gas.side_walls must be \"no_slip\" or \"free_slip\"");
  c.boundaries.x_walls = c.boundaries.y_walls = walls == "no_slip" ? SideWall::no_slip : SideWall::free_slip;
  if (!j.contains("spout")) return;
  const json& s = j.at("spout");
  refuse_unknown(s, "gas.spout", {"width_m", "depth_m", "velocity_m_s"});
  // A slot centred on the floor: width along x, depth along y.
  const double w = positive(s, "gas.spout", "width_m"), d = positive(s, "gas.spout", "depth_m");
  const double xc = 0.5 * (c.grid.lo.x + c.grid.hi.x), yc = 0.5 * (c.grid.lo.y + c.grid.hi.y);
  c.boundaries.patches.push_back({"spout", xc - w / 2, xc + w / 2, yc - d / 2, yc + d / 2,
                                  positive(s, "gas.spout", "velocity_m_s")});
}

void read_coupling(const json& j, CfdCase& c) {
  refuse_unknown(j, "coupling", {"dem_steps_per_gas_step", "adaptive", "duration_s", "average_from_s", "series_every",
                                 "kernel_half_width_diameters", "min_void_fraction", "max_lost_fraction",
                                 "snapshot_every_s"});
  c.coupled.dem_steps_per_gas_step = static_cast<int>(positive(j, "coupling", "dem_steps_per_gas_step", 10));
  c.coupled.adaptive = j.value("adaptive", true);
  c.duration_s = positive(j, "coupling", "duration_s");
  c.average_from_s = number(j, "coupling", "average_from_s", 0.0);
  if (!(c.average_from_s >= 0 && c.average_from_s < c.duration_s))
    throw Error("coupling.average_from_s must lie in [0, duration_s)");
  c.series_every = static_cast<long>(positive(j, "coupling", "series_every", 10));
  c.coupled.coupling.kernel_half_width_diameters =
      positive(j, "coupling", "kernel_half_width_diameters", c.coupled.coupling.kernel_half_width_diameters);
  c.coupled.coupling.min_void_fraction = positive(j, "coupling", "min_void_fraction", c.coupled.coupling.min_void_fraction);
  c.max_lost_fraction = number(j, "coupling", "max_lost_fraction", c.max_lost_fraction);
  // No value means "first and last only": 0 would read as "every step" to some and "never" to others.
  if (j.contains("snapshot_every_s")) {
    if (!j.at("snapshot_every_s").is_number() || !(j.at("snapshot_every_s").get<double>() > 0))
      throw Error("coupling.snapshot_every_s must be a number of seconds > 0 (leave it out for the first and last "
                  "snapshots only), got " + j.at("snapshot_every_s").dump());
    c.snapshot_every_s = number(j, "coupling", "snapshot_every_s");
  }
  c.coupled.validate();
}

void read_profiles(const json& j, CfdCase& c) {
  refuse_unknown(j, "profiles", {"heights_m", "slab_half_height_m", "depth_half_width_m", "bins"});
  if (!j.contains("heights_m") || !j.at("heights_m").is_array()) throw Error("profiles.heights_m must be an array");
  c.profiles.heights_m = j.at("heights_m").get<std::vector<double>>();
  c.profiles.slab_half_height_m = positive(j, "profiles", "slab_half_height_m", c.profiles.slab_half_height_m);
  c.profiles.depth_half_width_m = positive(j, "profiles", "depth_half_width_m", c.profiles.depth_half_width_m);
  c.profiles.bins = static_cast<int>(positive(j, "profiles", "bins", c.profiles.bins));
}

void read_grid(const json& j, CfdCase& c) {
  refuse_unknown(j, "grid", {"cells"});
  if (!j.contains("cells") || !j.at("cells").is_array() || j.at("cells").size() != 3)
    throw Error("grid.cells must be three integers");
  for (int a = 0; a < 3; ++a) c.grid.cells[a] = j.at("cells").at(a).get<int>();
  const dem::Domain& d = c.dem.setup.domain;
  c.grid.lo = {d.lo.x, d.lo.y, d.lo.z};
  c.grid.hi = {d.hi.x, d.hi.y, d.hi.z};
  (void)Grid(c.grid);  // validates counts and box now, with the case's name in the caller's message
}

}  // namespace

CfdCase cfd_case_from_json(json j, const std::filesystem::path& base_dir, const std::string& name,
                           const std::optional<std::string>& restitution, const dem::RestitutionOverrides& overrides) {
  try {
    refuse_unknown(j, "case", {"description", "dem", "grid", "gas", "coupling", "profiles"});
    CfdCase c;
    c.name = name;
    c.description = j.value("description", std::string());
    if (!j.contains("dem")) throw Error("case.dem: missing");
    if (restitution) override_restitution(j["dem"], *restitution);
    dem::apply_restitution_overrides(j["dem"], overrides);
    c.dem = dem::case_from_json(j.at("dem"), base_dir, name);
    read_grid(j.value("grid", json::object()), c);
    read_gas(j.value("gas", json::object()), c);
    read_coupling(j.value("coupling", json::object()), c);
    read_profiles(j.value("profiles", json::object()), c);
    make_drag_model(c.drag);  // an unknown name fails here, listing the known ones
    validate(c.boundaries, Grid(c.grid));
    return c;
  } catch (const UsageError&) {
    throw;
  } catch (const std::exception& e) {
    throw Error("case " + name + ": " + e.what());
  }
}

CfdCase load_cfd_case(const std::filesystem::path& path, const std::optional<std::string>& restitution,
                      const dem::RestitutionOverrides& overrides) {
  json j;
  try {
    j = json::parse(read_text_file(path));
  } catch (const json::exception& e) {
    throw Error(path.string() + ": not valid JSON: " + e.what());
  }
  return cfd_case_from_json(std::move(j), path.parent_path(), path.stem().string(), restitution, overrides);
}

}  // namespace cor::cfd

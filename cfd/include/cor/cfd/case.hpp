#pragma once
// A CFD-DEM case file (JSON; docs/cfd.md): the DEM part is a DEM case (docs/dem.md) whose time section is
// the settling run before the gas starts; the grid covers the DEM's domain; the gas section names the
// drag law, the background velocity and the spout slot; the coupling section the coupled duration, the
// averaging window and the DEM/gas step ratio. Unknown keys are refused (a typo must not silently fall
// back to a default).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cor/cfd/coupled.hpp"
#include "cor/cfd/gas.hpp"
#include "cor/cfd/grid.hpp"
#include "cor/cfd/solver.hpp"
#include "cor/dem/case.hpp"

namespace cor::cfd {

struct CfdCase {
  std::string name;
  std::string description;
  dem::Case dem;  // particles, walls, contact, restitution; its duration is the settling time (no gas)
  GridSpec grid;  // box = the DEM domain
  GasProperties gas;
  Boundaries boundaries;
  SolverSettings solver;  // gas.pressure_tolerance
  std::string drag = "bvk";
  CoupledSettings coupled;
  double duration_s = 0;         // coupled time after settling
  double average_from_s = 0;     // coupled time at which the averaging window opens
  long series_every = 10;        // gas steps between time-series rows
  double max_lost_fraction = 0.01;  // particles leaving through the outlet beyond this: an error
  // Coupled time between HDF5 snapshots (coupling.snapshot_every_s); none: the first and last only.
  std::optional<double> snapshot_every_s;
  ProfileSpec profiles;
};

// `restitution` replaces the DEM part's restitution section when given ("constant:E" or "table").
// Throws cor::Error naming the field.
CfdCase load_cfd_case(const std::filesystem::path& path, const std::optional<std::string>& restitution = {},
                      const dem::RestitutionOverrides& overrides = {});
CfdCase cfd_case_from_json(nlohmann::json j, const std::filesystem::path& base_dir, const std::string& name,
                           const std::optional<std::string>& restitution = {}, const dem::RestitutionOverrides& overrides = {});

}  // namespace cor::cfd

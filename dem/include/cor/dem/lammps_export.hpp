#pragma once
// A DEM case as a LAMMPS input deck for cor-lammps (pair_style gran/cor, fix wall/gran/cor; docs/lammps.md):
// DIR/in.lammps, DIR/particles.data (every particle's type, diameter, density, position and velocity, so a
// lattice, perturbed or file insertion starts from exactly the DEM's positions) and copies of the
// coefficient table and materials file the case names. What does not map is refused by name.
#include <filesystem>
#include <string>
#include <vector>

#include "cor/dem/case.hpp"

namespace cor::dem {

struct LammpsExport {
  std::vector<std::filesystem::path> files;  // written, in order
  std::vector<std::string> notes;            // what maps only approximately (also in in.lammps as comments)
  long steps = 0;
  double dt_s = 0;
};

// Throws cor::Error naming the case feature that does not map (a wall plane not normal to an axis, an
// unbounded domain, e_t, a material with several temperatures, ...). Files are written whole or not at all.
LammpsExport export_lammps(const Case& c, const std::filesystem::path& out_dir);

}  // namespace cor::dem

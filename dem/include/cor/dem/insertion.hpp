#pragma once
// Particle insertion: a simple-cubic lattice filling a region, optionally perturbed, or positions from a
// CSV file.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "cor/dem/vec3.hpp"

namespace cor::dem {

struct LatticeSpec {
  double spacing_m = 0;
  Vec3 origin_fraction{0.5, 0.5, 0.5};  // lattice points at (i + origin) * spacing
  Vec3 region_lo, region_hi;            // points inside, bounds included
};

// Lattice points of LAMMPS's `lattice sc a origin ox oy oz` + `create_atoms ... region`, each coordinate
// computed as i*a + a*o in double precision as LAMMPS does (so that perturbations seeded from the
// coordinates agree bit for bit). Ordered z, then y, then x.
std::vector<Vec3> lattice_points(const LatticeSpec& spec);

// Perturbations. "lammps": LAMMPS/LIGGGHTS `displace_atoms all random dx dy dz seed`, which reseeds a
// Park-Miller generator from a hash of the seed and each atom's coordinates, so a displacement depends only
// on the point and the seed (the peer benchmark starts from exactly the peers' positions).
// "mt19937": uniform in [-amplitude, amplitude) per coordinate from one std::mt19937_64 stream.
void perturb_lammps(std::vector<Vec3>& points, const Vec3& amplitude_m, std::int32_t seed);
void perturb_mt19937(std::vector<Vec3>& points, const Vec3& amplitude_m, std::uint64_t seed);

// A CSV with columns x_m,y_m,z_m (and optionally radius_m); errors name the file and line.
struct PositionRow {
  Vec3 position;
  double radius_m = 0;  // 0: not given
};
std::vector<PositionRow> read_positions(const std::filesystem::path& path);

}  // namespace cor::dem

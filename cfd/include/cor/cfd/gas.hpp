#pragma once
// The gas's material data and the boundaries of the box: velocity inlets on the bottom (a background
// distributor everywhere plus rectangular patches such as a spout slot), a pressure outlet on the top and
// walls on the four sides.
#include <string>
#include <vector>

#include "cor/cfd/grid.hpp"

namespace cor::cfd {

inline constexpr double kUniversalGasConstant = 8.314462618;  // J/(mol K)

struct GasProperties {
  double temperature_K = 298.0;
  double viscosity_Pa_s = 1.8e-5;
  double pressure_Pa = 101325.0;      // the operating (thermodynamic) pressure
  double molar_mass_kg_mol = 0.028965;  // dry air
  // Ideal gas law at the operating pressure and gas temperature: rho = p M / (R T). The flow is treated
  // as incompressible (Mach < 0.3 even in a 90 m/s spout), so the density is one constant per run.
  double density_kg_m3() const;
  void validate() const;  // throws cor::Error naming the bad value
};

// A rectangle of the bottom face, [x_lo, x_hi] x [y_lo, y_hi], through which gas enters at a given
// superficial velocity (volume flow per unit area, m/s). Cells are assigned by their centre.
struct InletPatch {
  std::string name = "spout";
  double x_lo = 0, x_hi = 0, y_lo = 0, y_hi = 0;
  double superficial_velocity_m_s = 0;
};

enum class SideWall { no_slip, free_slip };

struct Boundaries {
  double background_velocity_m_s = 0;  // superficial, through the bottom outside every patch
  std::vector<InletPatch> patches;      // later patches override earlier ones where they overlap
  double outlet_pressure_Pa = 0;       // gauge pressure at the top face
  SideWall x_walls = SideWall::no_slip;  // the faces normal to x
  SideWall y_walls = SideWall::no_slip;  // the faces normal to y
};

// Throws cor::Error when a patch is empty, lies (even partly) outside the bottom face or covers no cell.
void validate(const Boundaries& boundaries, const Grid& grid);

// Superficial inlet velocity of each bottom face (i, j), indexed i + nx * j.
std::vector<double> bottom_inflow(const Boundaries& boundaries, const Grid& grid);

}  // namespace cor::cfd

#include "cor/cfd/gas.hpp"

#include <cmath>
#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

double GasProperties::density_kg_m3() const {
  return pressure_Pa * molar_mass_kg_mol / (kUniversalGasConstant * temperature_K);
}

void GasProperties::validate() const {
  auto require_positive = [](double value, const char* what) {
    if (!(value > 0) || !std::isfinite(value))
      throw Error(std::string("gas: ") + what + " must be positive and finite, got " + std::to_string(value));
  };
  require_positive(temperature_K, "temperature_K");
  require_positive(viscosity_Pa_s, "viscosity_Pa_s");
  require_positive(pressure_Pa, "pressure_Pa");
  require_positive(molar_mass_kg_mol, "molar_mass_kg_mol");
}

namespace {

bool covers(const InletPatch& p, double x, double y) {
  return x >= p.x_lo && x <= p.x_hi && y >= p.y_lo && y <= p.y_hi;
}

}  // namespace

void validate(const Boundaries& boundaries, const Grid& grid) {
  if (!std::isfinite(boundaries.background_velocity_m_s) || !std::isfinite(boundaries.outlet_pressure_Pa))
    throw Error("boundaries: background velocity and outlet pressure must be finite");
  const double slack = 1e-12 * (grid.hi(0) - grid.lo(0) + grid.hi(1) - grid.lo(1));
  for (const InletPatch& p : boundaries.patches) {
    const std::string name = "inlet patch '" + p.name + "'";
    if (!(p.x_hi > p.x_lo && p.y_hi > p.y_lo)) throw Error(name + ": empty rectangle (hi must exceed lo)");
    if (p.x_lo < grid.lo(0) - slack || p.x_hi > grid.hi(0) + slack || p.y_lo < grid.lo(1) - slack ||
        p.y_hi > grid.hi(1) + slack)
      throw Error(name + ": lies outside the bottom face [" + std::to_string(grid.lo(0)) + ", " +
                  std::to_string(grid.hi(0)) + "] x [" + std::to_string(grid.lo(1)) + ", " +
                  std::to_string(grid.hi(1)) + "]");
    if (!std::isfinite(p.superficial_velocity_m_s)) throw Error(name + ": velocity must be finite");
    bool any = false;
    for (int j = 0; j < grid.n(1) && !any; ++j)
      for (int i = 0; i < grid.n(0) && !any; ++i)
        any = covers(p, grid.cell_centre(0, i), grid.cell_centre(1, j));
    if (!any) throw Error(name + ": covers no cell centre of the bottom face; refine the grid or widen it");
  }
}

std::vector<double> bottom_inflow(const Boundaries& boundaries, const Grid& grid) {
  std::vector<double> inflow(static_cast<size_t>(grid.n(0)) * grid.n(1), boundaries.background_velocity_m_s);
  for (int j = 0; j < grid.n(1); ++j)
    for (int i = 0; i < grid.n(0); ++i)
      for (const InletPatch& p : boundaries.patches)
        if (covers(p, grid.cell_centre(0, i), grid.cell_centre(1, j)))
          inflow[i + static_cast<size_t>(grid.n(0)) * j] = p.superficial_velocity_m_s;
  return inflow;
}

}  // namespace cor::cfd

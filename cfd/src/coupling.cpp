#include "cor/cfd/coupling.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

double sphere_volume(double radius) { return 4.0 / 3.0 * std::numbers::pi * radius * radius * radius; }

void CouplingSettings::validate() const {
  if (!(kernel_half_width_diameters > 0) || !std::isfinite(kernel_half_width_diameters))
    throw Error("coupling: kernel_half_width_diameters must be positive");
  if (!(min_void_fraction > 0 && min_void_fraction < 1))
    throw Error("coupling: min_void_fraction must lie in (0, 1)");
}

Coupling::Coupling(const Grid& grid, const DragModel& drag, CouplingSettings settings)
    : grid_(grid), drag_(drag), settings_(settings) {
  settings_.validate();
}

// Hat-kernel weights of one particle over the cells within reach, normalised to one.
void Coupling::spread(size_t particle, const Vec3& x, double diameter) {
  Index3 first, last;
  std::array<double, 3> half;
  for (int a = 0; a < 3; ++a) {
    half[a] = std::max(settings_.kernel_half_width_diameters * diameter, grid_.h(a));
    first[a] = std::max(0, static_cast<int>(std::floor((x[a] - half[a] - grid_.lo(a)) / grid_.h(a) - 0.5)));
    last[a] = std::min(grid_.n(a) - 1, static_cast<int>(std::ceil((x[a] + half[a] - grid_.lo(a)) / grid_.h(a) - 0.5)));
  }
  const size_t begin = weights_.size();
  double total = 0;
  for (int k = first[2]; k <= last[2]; ++k)
    for (int j = first[1]; j <= last[1]; ++j)
      for (int i = first[0]; i <= last[0]; ++i) {
        const Index3 c{i, j, k};
        double w = 1;
        for (int a = 0; a < 3; ++a) w *= std::max(0.0, 1 - std::abs(grid_.cell_centre(a, c[a]) - x[a]) / half[a]);
        if (w > 0) {
          weights_.push_back({grid_.cell(c), w});
          total += w;
        }
      }
  if (!(total > 0)) throw Error("coupling: particle " + std::to_string(particle) + " reaches no cell centre");
  for (size_t n = begin; n < weights_.size(); ++n) weights_[n].w /= total;
}

void Coupling::deposit(const ParticleView& particles) {
  const size_t count = particles.positions.size();
  if (particles.radii.size() != count || particles.velocities.size() != count)
    throw Error("coupling: positions, velocities and radii differ in length");
  first_.assign(1, 0);
  weights_.clear();
  std::vector<double> solids(grid_.cell_count(), 0);
  solids_on_grid_ = 0;
  for (size_t p = 0; p < count; ++p) {
    const Vec3& x = particles.positions[p];
    if (!grid_.contains(x))
      throw Error("coupling: particle " + std::to_string(p) + " at (" + std::to_string(x.x) + ", " +
                  std::to_string(x.y) + ", " + std::to_string(x.z) + ") is outside the gas grid");
    if (!(particles.radii[p] > 0)) throw Error("coupling: particle " + std::to_string(p) + " has radius <= 0");
    spread(p, x, 2 * particles.radii[p]);
    const double volume = sphere_volume(particles.radii[p]);
    for (size_t n = first_.back(); n < weights_.size(); ++n) solids[weights_[n].cell] += weights_[n].w * volume;
    first_.push_back(weights_.size());
    solids_on_grid_ += volume;
  }
  eps_.resize(grid_.cell_count());
  clipped_ = 0;
  for (size_t c = 0; c < eps_.size(); ++c) {
    const double eps = 1 - solids[c] / grid_.cell_volume();
    eps_[c] = std::max(eps, settings_.min_void_fraction);
    clipped_ += (eps_[c] - eps) * grid_.cell_volume();
  }
}

ParticleForces Coupling::forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange) const {
  const size_t count = particles.positions.size();
  if (first_.size() != count + 1) throw Error("coupling: forces() needs deposit() with the same particles first");
  ParticleForces out;
  out.drag.resize(count);
  out.pressure_gradient.resize(count);
  out.void_fraction.resize(count);
  out.reynolds.resize(count);
  exchange.clear();
  const Index3 n{grid_.n(0), grid_.n(1), grid_.n(2)};
  auto cell_index = [&](size_t id) {
    const int i = static_cast<int>(id % n[0]), j = static_cast<int>((id / n[0]) % n[1]),
              k = static_cast<int>(id / (static_cast<size_t>(n[0]) * n[1]));
    return Index3{i, j, k};
  };
  const double inverse_cell_volume = 1 / grid_.cell_volume();
  for (size_t p = 0; p < count; ++p) {
    double eps = 0;
    Vec3 u, grad_p;
    for (size_t m = first_[p]; m < first_[p + 1]; ++m) {
      const Weight& wt = weights_[m];
      const Index3 c = cell_index(wt.cell);
      const Vec3 uc = gas.cell_velocity(c), gc = gas.cell_pressure_gradient(c);
      eps += wt.w * gas.void_fraction()[wt.cell];
      for (int a = 0; a < 3; ++a) {
        u[a] += wt.w * uc[a];
        grad_p[a] += wt.w * gc[a];
      }
    }
    const Vec3& v = particles.velocities[p];
    const Vec3 slip{u.x - v.x, u.y - v.y, u.z - v.z};
    const double diameter = 2 * particles.radii[p], volume = sphere_volume(particles.radii[p]);
    const DragInput in{eps, std::sqrt(slip.x * slip.x + slip.y * slip.y + slip.z * slip.z), diameter,
                       gas.density(), gas.viscosity()};
    const double k_vp = drag_.coefficient(in) * volume;  // force per unit slip [kg/s]
    out.void_fraction[p] = eps;
    out.reynolds[p] = in.reynolds();
    for (int a = 0; a < 3; ++a) {
      out.drag[p][a] = k_vp * slip[a];
      out.pressure_gradient[p][a] = -volume * grad_p[a];
    }
    for (size_t m = first_[p]; m < first_[p + 1]; ++m) {
      const Weight& wt = weights_[m];
      const double beta = wt.w * k_vp * inverse_cell_volume;
      exchange.beta[wt.cell] += beta;
      for (int a = 0; a < 3; ++a) exchange.beta_velocity[a][wt.cell] += beta * v[a];
    }
  }
  return out;
}

}  // namespace cor::cfd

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

// Hat-kernel weights of one particle over the cells within reach, normalised to one. The kernel is a
// product of one hat per axis, so the weights are products of per-axis weights, each axis normalised alone
// (the sum of the products is the product of the sums).
void Coupling::spread(size_t particle, const Vec3& x, double diameter) {
  constexpr int kMaxReach = 16;  // cells per axis: a kernel of half-width h reaches 2-3
  std::array<std::array<double, kMaxReach>, 3> weight;
  std::array<std::array<size_t, kMaxReach>, 3> offset;
  std::array<int, 3> count{};
  std::array<double, 3> inverse_total{};
  const std::array<size_t, 3> stride{1, static_cast<size_t>(grid_.n(0)),
                                     static_cast<size_t>(grid_.n(0)) * grid_.n(1)};
  for (int a = 0; a < 3; ++a) {
    const double half = std::max(settings_.kernel_half_width_diameters * diameter, grid_.h(a));
    const int first = std::max(0, static_cast<int>(std::floor((x[a] - half - grid_.lo(a)) / grid_.h(a) - 0.5)));
    const int last = std::min(grid_.n(a) - 1, static_cast<int>(std::ceil((x[a] + half - grid_.lo(a)) / grid_.h(a) - 0.5)));
    double total = 0;
    for (int c = first; c <= last && count[a] < kMaxReach; ++c) {
      const double w = 1 - std::abs(grid_.cell_centre(a, c) - x[a]) / half;
      if (!(w > 0)) continue;
      weight[a][count[a]] = w;
      offset[a][count[a]++] = stride[a] * c;
      total += w;
    }
    if (!(total > 0)) throw Error("coupling: particle " + std::to_string(particle) + " reaches no cell centre");
    inverse_total[a] = 1 / total;
  }
  const double scale = inverse_total[0] * inverse_total[1] * inverse_total[2];
  for (int k = 0; k < count[2]; ++k)
    for (int j = 0; j < count[1]; ++j) {
      const double wjk = scale * weight[1][j] * weight[2][k];
      for (int i = 0; i < count[0]; ++i) weights_.push_back({offset[0][i] + offset[1][j] + offset[2][k], wjk * weight[0][i]});
    }
}

void Coupling::deposit(const ParticleView& particles) {
  const size_t count = particles.positions.size();
  if (particles.radii.size() != count || particles.velocities.size() != count)
    throw Error("coupling: positions, velocities and radii differ in length");
  first_.assign(1, 0);
  weights_.clear();
  std::vector<double>& solids = solids_;
  solids.assign(grid_.cell_count(), 0.0);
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
  ParticleForces out;
  forces(particles, gas, exchange, out);
  return out;
}

// Only the cells some particle reaches (those holding solids: a bed fills a fifth of the spouted bed's box).
void Coupling::sample_gas(const GasSolver& gas) const {
  cell_velocity_.resize(grid_.cell_count());
  cell_pressure_gradient_.resize(grid_.cell_count());
  for (int k = 0; k < grid_.n(2); ++k)
    for (int j = 0; j < grid_.n(1); ++j)
      for (int i = 0; i < grid_.n(0); ++i) {
        const size_t id = grid_.cell(i, j, k);
        if (!(solids_[id] > 0)) continue;
        cell_velocity_[id] = gas.cell_velocity({i, j, k});
        cell_pressure_gradient_[id] = gas.cell_pressure_gradient({i, j, k});
      }
}

void Coupling::forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange,
                      ParticleForces& out) const {
  const size_t count = particles.positions.size();
  if (first_.size() != count + 1) throw Error("coupling: forces() needs deposit() with the same particles first");
  out.drag.resize(count);
  out.pressure_gradient.resize(count);
  out.void_fraction.resize(count);
  out.reynolds.resize(count);
  exchange.clear();
  sample_gas(gas);
  const std::vector<double>& gas_eps = gas.void_fraction();
  const double inverse_cell_volume = 1 / grid_.cell_volume();
  for (size_t p = 0; p < count; ++p) {
    double eps = 0;
    Vec3 u, grad_p;
    for (size_t m = first_[p]; m < first_[p + 1]; ++m) {
      const Weight& wt = weights_[m];
      const Vec3& uc = cell_velocity_[wt.cell];
      const Vec3& gc = cell_pressure_gradient_[wt.cell];
      eps += wt.w * gas_eps[wt.cell];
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
}

}  // namespace cor::cfd

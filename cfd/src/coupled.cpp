#include "cor/cfd/coupled.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

void CoupledSettings::validate() const {
  if (dem_steps_per_gas_step < 1 || dem_steps_per_gas_step > kMaxDemStepsPerGasStep)
    throw Error("coupled: dem_steps_per_gas_step must lie in [1, " + std::to_string(kMaxDemStepsPerGasStep) +
                "], got " + std::to_string(dem_steps_per_gas_step));
  if (!(gravity_mps2 >= 0) || !std::isfinite(gravity_mps2)) throw Error("coupled: gravity_mps2 must be >= 0");
  coupling.validate();
}

CoupledSimulation::CoupledSimulation(dem::Simulation& dem, GasSolver& gas, const DragModel& drag,
                                     CoupledSettings settings)
    : dem_(dem), gas_(gas), settings_(settings), coupling_(gas.grid(), drag, settings.coupling),
      exchange_(gas.grid()) {
  settings_.validate();
  refresh_view();
  coupling_.deposit({positions_, velocities_, dem_.radii()});
  gas_.initialise_void_fraction(coupling_.void_fraction());
}

void CoupledSimulation::refresh_view() {
  const auto& x = dem_.positions();
  const auto& v = dem_.velocities();
  positions_.resize(x.size());
  velocities_.resize(v.size());
  for (size_t i = 0; i < x.size(); ++i) {
    positions_[i] = {x[i].x, x[i].y, x[i].z};
    velocities_[i] = {v[i].x, v[i].y, v[i].z};
  }
}

StepReport CoupledSimulation::step() {
  using Clock = std::chrono::steady_clock;
  auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  const auto t0 = Clock::now();
  // The weights of the last deposit belong to the current positions (nothing moved since).
  coupling_.forces({positions_, velocities_, dem_.radii()}, gas_, exchange_, forces_);
  std::vector<dem::Vec3> external(forces_.drag.size());  // the DEM keeps it: its own allocation each step
  for (size_t i = 0; i < external.size(); ++i) {
    const Vec3& d = forces_.drag[i];
    const Vec3& p = forces_.pressure_gradient[i];
    external[i] = {d.x + p.x, d.y + p.y, d.z + p.z};
  }
  dem_.set_external_forces(std::move(external));
  const int n = dem_steps_for_next_gas_step();
  const auto t1 = Clock::now();
  dem_.run(n);
  const auto t2 = Clock::now();
  refresh_view();
  coupling_.deposit({positions_, velocities_, dem_.radii()});
  gas_.set_void_fraction(coupling_.void_fraction());
  const auto t3 = Clock::now();
  const StepReport report = gas_.step(n * dem_.dt(), &exchange_);
  times_.forces_s += seconds(t0, t1);
  times_.dem_s += seconds(t1, t2);
  times_.deposit_s += seconds(t2, t3);
  times_.gas_s += seconds(t3, Clock::now());
  times_.predictor_s += report.predictor_wall_s;
  times_.pressure_s += report.pressure_wall_s;
  last_iterations_ = report.pressure_iterations;
  last_sweeps_ = report.momentum_sweeps;
  return report;
}

// As many DEM steps as the gas's stability limit at its current velocity allows (with a margin: the limit
// is the solver's own check), at most the configured ratio. When not even one fits, the gas step refuses
// and names the Courant number.
int CoupledSimulation::dem_steps_for_next_gas_step() const {
  if (!settings_.adaptive) return settings_.dem_steps_per_gas_step;
  const double fit = std::floor(kStabilityMargin * gas_.max_stable_dt() / dem_.dt());
  return static_cast<int>(std::clamp(fit, 1.0, static_cast<double>(settings_.dem_steps_per_gas_step)));
}

double CoupledSimulation::floor_area() const {
  const Grid& g = gas_.grid();
  return (g.hi(0) - g.lo(0)) * (g.hi(1) - g.lo(1));
}

double CoupledSimulation::bed_weight_per_area_Pa() const {
  const double g = settings_.gravity_mps2;
  double weight = 0;
  for (size_t i = 0; i < dem_.size(); ++i) {
    const double rho_p = dem_.mass(i) / sphere_volume(dem_.radii()[i]);
    weight += dem_.mass(i) * g * (1 - gas_.density() / rho_p);
  }
  return weight / floor_area();
}

double CoupledSimulation::bed_solid_fraction() const {
  double volume = 0;
  for (double r : dem_.radii()) volume += sphere_volume(r);
  const double h = sample().bed_height_m;
  return h > 0 ? volume / (floor_area() * h) : 0.0;
}

double CoupledSimulation::layer_mean_pressure(int k) const {
  const Grid& g = gas_.grid();
  double sum = 0;
  for (int j = 0; j < g.n(1); ++j)
    for (int i = 0; i < g.n(0); ++i) sum += gas_.pressure()[g.cell(i, j, k)];
  return sum / (static_cast<double>(g.n(0)) * g.n(1));
}

// Floor to top face, as pressure taps at the distributor and the outlet see it: the cell-centre pressures
// are extrapolated linearly half a cell to each face (the bottom half-cell lies in the bed and carries its
// share of the drop: 10% of it in a 5-cell bed), and the gas's own column, rho_g g L, is removed (p
// includes it). In a fluidized bed this equals the buoyant bed weight per area.
double CoupledSimulation::bed_pressure_drop() const {
  const Grid& g = gas_.grid();
  const int top = g.n(2) - 1;
  if (top == 0) return 0.0;  // one layer: no gradient to extrapolate with
  const double p_floor = 1.5 * layer_mean_pressure(0) - 0.5 * layer_mean_pressure(1);
  const double p_top = 1.5 * layer_mean_pressure(top) - 0.5 * layer_mean_pressure(top - 1);
  return p_floor - p_top - gas_.density() * settings_.gravity_mps2 * (g.hi(2) - g.lo(2));
}

BedSample CoupledSimulation::sample() const {
  BedSample s;
  s.time_s = gas_.time();
  s.particles = static_cast<long>(dem_.size());
  s.pressure_iterations = last_iterations_;
  s.momentum_sweeps = last_sweeps_;
  s.pressure_drop_Pa = bed_pressure_drop();
  if (dem_.size() == 0) return s;
  const double floor = gas_.grid().lo(2);
  std::vector<double> tops(dem_.size());
  double sum_z = 0, sum_vz = 0;
  for (size_t i = 0; i < dem_.size(); ++i) {
    sum_z += dem_.positions()[i].z - floor;
    sum_vz += dem_.velocities()[i].z;
    tops[i] = dem_.positions()[i].z + dem_.radii()[i] - floor;
  }
  const double n = static_cast<double>(dem_.size());
  s.bed_height_m = 2 * sum_z / n;
  s.mean_vz_mps = sum_vz / n;
  const size_t q = std::min(tops.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(tops.size())));
  std::nth_element(tops.begin(), tops.begin() + static_cast<long>(q), tops.end());
  s.top_height_m = tops[q];
  // The kinetic energies only: dem::Simulation::energies() also sums the contact springs over the whole
  // neighbour list, 5 ms for the full bed, and sample() runs at every gas step of the averaging window.
  // Solid spheres, I = 2/5 m r^2, as in the DEM.
  double translational = 0, rotational = 0;
  for (size_t i = 0; i < dem_.size(); ++i) {
    const dem::Vec3& v = dem_.velocities()[i];
    const dem::Vec3& w = dem_.angular_velocities()[i];
    const double r = dem_.radii()[i];
    translational += 0.5 * dem_.mass(i) * (v.x * v.x + v.y * v.y + v.z * v.z);
    rotational += 0.2 * dem_.mass(i) * r * r * (w.x * w.x + w.y * w.y + w.z * w.z);
  }
  s.ke_translational_J = translational / n;
  s.ke_rotational_J = rotational / n;
  return s;
}

VelocityProfile::VelocityProfile(ProfileSpec spec, double x_lo, double x_hi, double y_centre, double floor_z)
    : spec_(std::move(spec)), x_lo_(x_lo), x_hi_(x_hi), y_centre_(y_centre), floor_z_(floor_z) {
  if (spec_.heights_m.empty()) throw Error("profile: no heights given");
  if (spec_.bins < 1) throw Error("profile: bins must be >= 1");
  if (!(spec_.slab_half_height_m > 0) || !(spec_.depth_half_width_m > 0) || !(x_hi_ > x_lo_))
    throw Error("profile: slab half-height, depth half-width and width must be positive");
  sum_.assign(spec_.heights_m.size() * spec_.bins, 0.0);
  count_.assign(sum_.size(), 0);
}

void VelocityProfile::accumulate(const dem::Simulation& dem) {
  const double bin_width = (x_hi_ - x_lo_) / spec_.bins;
  for (size_t i = 0; i < dem.size(); ++i) {
    const dem::Vec3& x = dem.positions()[i];
    if (std::abs(x.y - y_centre_) >= spec_.depth_half_width_m) continue;
    const int b = std::clamp(static_cast<int>((x.x - x_lo_) / bin_width), 0, spec_.bins - 1);
    for (size_t h = 0; h < spec_.heights_m.size(); ++h) {
      if (std::abs(x.z - floor_z_ - spec_.heights_m[h]) >= spec_.slab_half_height_m) continue;
      sum_[h * spec_.bins + b] += dem.velocities()[i].z;
      ++count_[h * spec_.bins + b];
    }
  }
  ++samples_;
}

double VelocityProfile::bin_centre(int bin) const { return x_lo_ + (bin + 0.5) * (x_hi_ - x_lo_) / spec_.bins; }

double VelocityProfile::mean_vz(size_t h, int b) const {
  const long c = count(h, b);
  return c > 0 ? sum_[h * spec_.bins + b] / static_cast<double>(c) : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace cor::cfd

#pragma once
// Particles <-> gas, written against plain spans so that any particle integrator can use it (the bundled
// DEM needs only an external-force hook; docs/cfd.md says which).
//
// Each particle spreads over the cells whose centres lie within a tensor-product hat kernel of half-width
// max(kernel_half_width_diameters * d, h) per axis; the weights are normalised to sum to one over the
// cells inside the box, so the total particle volume on the grid equals the particles' volume (near walls
// too). The same weights gather the gas quantities back to the particle (void fraction, velocity,
// pressure gradient) and scatter the drag coefficient to the gas, so that action and reaction act on the
// same cells.
#include <span>
#include <vector>

#include "cor/cfd/drag.hpp"
#include "cor/cfd/grid.hpp"
#include "cor/cfd/solver.hpp"

namespace cor::cfd {

struct ParticleView {
  std::span<const Vec3> positions;
  std::span<const Vec3> velocities;
  std::span<const double> radii;
};

struct CouplingSettings {
  double kernel_half_width_diameters = 1.0;  // full kernel width 2 d; cells of ~1.5 d get 2-3 cells per axis
  double min_void_fraction = 0.3;            // eps is clipped here (the clipped volume is reported)
  void validate() const;
};

// Fluid force on each particle, split so that the caller can report them.
struct ParticleForces {
  std::vector<Vec3> drag;               // K V_p (u_g - v_p)
  std::vector<Vec3> pressure_gradient;  // -V_p grad p
  std::vector<double> void_fraction;    // eps seen by the particle
  std::vector<double> reynolds;
};

class Coupling {
 public:
  // Throws cor::Error on invalid settings.
  Coupling(const Grid& grid, const DragModel& drag, CouplingSettings settings = {});

  // Kernel weights of every particle and the void fraction they leave. Throws cor::Error naming the first
  // particle outside the grid's box or with a non-positive radius.
  void deposit(const ParticleView& particles);
  const std::vector<double>& void_fraction() const { return eps_; }
  double solids_volume_on_grid() const { return solids_on_grid_; }
  double clipped_solids_volume() const { return clipped_; }  // volume lost to min_void_fraction

  // Drag and pressure-gradient force on each particle from the gas's current state, and the matching
  // implicit exchange for the gas (deposit() first, with the same particles).
  ParticleForces forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange) const;
  // The same into `out`, reusing its storage (the coupled loop calls this every gas step).
  void forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange, ParticleForces& out) const;

 private:
  struct Weight {
    size_t cell;
    double w;
  };
  void spread(size_t particle, const Vec3& x, double diameter);
  void sample_gas(const GasSolver& gas) const;

  Grid grid_;
  const DragModel& drag_;
  CouplingSettings settings_;
  std::vector<size_t> first_;  // particle p's weights: weights_[first_[p] .. first_[p+1])
  std::vector<Weight> weights_;
  std::vector<double> eps_;
  std::vector<double> solids_;  // deposit's per-cell solid volume, kept to avoid a per-step allocation
  // forces()'s per-cell gas velocity and pressure gradient, sampled once per call rather than once per
  // weight (scratch: forces() stays logically const, but two threads must not call it on one Coupling).
  mutable std::vector<Vec3> cell_velocity_, cell_pressure_gradient_;
  double solids_on_grid_ = 0, clipped_ = 0;
};

double sphere_volume(double radius);

}  // namespace cor::cfd

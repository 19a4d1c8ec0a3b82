#pragma once
// The CFD-DEM driver: the bundled DEM (cor::dem::Simulation) and the gas solver, advanced together. One
// coupled step is one gas step of n DEM steps:
//
//   forces from the gas at t on the particles at t (Coupling::forces, which also fills the implicit
//   exchange beta for the gas) -> DEM external forces, held constant over the n DEM steps (as MFIX and
//   CFDEM do) -> n DEM steps -> particle volume at t + dt deposited -> gas step to t + dt with that void
//   fraction (its change is the continuity source) and the exchange from t.
//
// The particle arrays are copied between the DEM's Vec3 and the gas's Vec3 each step (same layout, but
// distinct types: a reinterpret_cast would break strict aliasing; the copy costs far less than a step).
// The DEM and the gas solver are owned by the caller and must outlive the driver.
#include <vector>

#include "cor/cfd/coupling.hpp"
#include "cor/cfd/solver.hpp"
#include "cor/dem/simulation.hpp"

namespace cor::cfd {

struct CoupledSettings {
  int dem_steps_per_gas_step = 10;  // with `adaptive`, the most per gas step
  // Fewer DEM steps per gas step when the gas's Courant/viscous limit (at its current velocity) needs it:
  // a spout's interstitial velocity changes by 2-3x as the bed above the slot opens.
  bool adaptive = false;
  CouplingSettings coupling;
  // |g| for the bed weight and the gas column in the pressure drop; the solvers' own gravity (neither
  // exposes it) must be this, along -z.
  double gravity_mps2 = 9.81;
  // A ratio beyond this is an input error: the drag would be held constant over too long a time.
  static constexpr int kMaxDemStepsPerGasStep = 1000;
  void validate() const;
};

// Bed state at one instant; energies are per particle.
struct BedSample {
  double time_s = 0;
  long particles = 0;
  double bed_height_m = 0;   // twice the mean particle-centre height above the floor (H for a uniform bed)
  double top_height_m = 0;   // 95th percentile of the particle tops (z + r) above the floor
  double pressure_drop_Pa = 0;  // floor to top face (extrapolated layer means), less the gas's own column
  double ke_translational_J = 0;
  double ke_rotational_J = 0;
  double mean_vz_mps = 0;
  int pressure_iterations = 0;  // of the last gas step
  int momentum_sweeps = 0;      // of the last gas step's implicit predictor (0: explicit)
};

// Wall time (steady clock) spent in each part of the coupled steps so far, summed over the steps.
struct CoupledWallTimes {
  double forces_s = 0;     // Coupling::forces (gas sampled at the particles, drag, exchange) and the copy to the DEM
  double dem_s = 0;        // the n DEM steps
  double deposit_s = 0;    // the particle arrays copied and their volume deposited (void fraction)
  double gas_s = 0;        // GasSolver::step, of which:
  double predictor_s = 0;  //   the momentum predictor
  double pressure_s = 0;   //   the pressure solve
};

class CoupledSimulation {
 public:
  // Deposits the particles and gives the gas their void fraction as its starting state (no continuity
  // source). Throws cor::Error on invalid settings, a grid whose box the particles leave, or a DEM whose
  // particles do not fit the grid.
  CoupledSimulation(dem::Simulation& dem, GasSolver& gas, const DragModel& drag, CoupledSettings settings = {});

  // One gas step (n DEM steps). Throws cor::Error from either solver (Courant, pressure divergence, DEM).
  StepReport step();
  // The next gas step's dt (n DEM steps).
  double gas_dt() const { return dem_.dt() * dem_steps_for_next_gas_step(); }
  int dem_steps_for_next_gas_step() const;
  double time() const { return gas_.time(); }

  BedSample sample() const;
  // Buoyant weight of the particles per unit floor area: sum m_i g (1 - rho_g/rho_p) / A. At fluidization
  // the pressure drop (gas column removed) equals it.
  double bed_weight_per_area_Pa() const;
  // Solids volume fraction of the bed: particle volume / (floor area * bed_height_m).
  double bed_solid_fraction() const;

  const CoupledWallTimes& wall_times() const { return times_; }
  const Coupling& coupling() const { return coupling_; }
  const ParticleForces& last_forces() const { return forces_; }
  const dem::Simulation& dem() const { return dem_; }
  const GasSolver& gas() const { return gas_; }

 private:
  static constexpr double kStabilityMargin = 0.9;
  void refresh_view();
  double floor_area() const;
  double layer_mean_pressure(int k) const;
  double bed_pressure_drop() const;

  dem::Simulation& dem_;
  GasSolver& gas_;
  CoupledSettings settings_;
  Coupling coupling_;
  MomentumExchange exchange_;
  ParticleForces forces_;
  std::vector<Vec3> positions_, velocities_;
  int last_iterations_ = 0;
  int last_sweeps_ = 0;
  CoupledWallTimes times_;
};

// Time-averaged vertical particle velocity across the width (x) in horizontal slabs at given heights,
// restricted to a central slab in depth (y), as Link et al. (2008) measured.
struct ProfileSpec {
  std::vector<double> heights_m;  // slab centres above the floor
  double slab_half_height_m = 0.01;
  double depth_half_width_m = 0.01;  // |y - y_centre| below this
  int bins = 10;                  // across the width
};

class VelocityProfile {
 public:
  // Throws cor::Error for no heights, fewer than 1 bin or non-positive widths.
  VelocityProfile(ProfileSpec spec, double x_lo, double x_hi, double y_centre, double floor_z);
  void accumulate(const dem::Simulation& dem);
  double bin_centre(int bin) const;
  // Particle-weighted mean vz in slab h, bin b over all accumulated instants (NaN when no particle came).
  double mean_vz(size_t h, int b) const;
  long count(size_t h, int b) const { return count_[h * spec_.bins + b]; }
  const ProfileSpec& spec() const { return spec_; }
  long samples() const { return samples_; }

 private:
  ProfileSpec spec_;
  double x_lo_, x_hi_, y_centre_, floor_z_;
  std::vector<double> sum_;
  std::vector<long> count_;
  long samples_ = 0;
};

}  // namespace cor::cfd

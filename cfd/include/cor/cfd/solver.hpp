#pragma once
// Volume-averaged incompressible gas flow, Model A (MFIX's default, "set II" of Zhou et al. 2010): the
// gas carries -eps grad p and the particles feel the pressure-gradient force -V_p grad p besides drag.
//
//   d(eps)/dt + div(eps u) = 0
//   eps rho (du/dt + u.grad u) = -eps grad p + eps mu lap u + eps rho g + beta (v_s - u)
//
// on a staggered (MAC) grid, one fractional step per call: a predictor with the exchange coefficient beta
// implicit on the diagonal, then a projection whose pressure Poisson equation div(eps^2/a grad p) =
// div(eps u*) + d(eps)/dt (a the momentum diagonal) is solved matrix-free by conjugate gradients
// preconditioned with a geometric multigrid V-cycle (pressure.hpp), warm-started from the last pressure.
// Two predictors (SolverSettings::convection), both first-order upwind convection and central viscous terms:
//  - explicit: u* from the old velocity; a = eps rho/dt + beta; stable for Courant <= 1 and the viscous limit.
//  - implicit (backward Euler, the advecting velocity lagged, as MFIX's default scheme): convection and
//    viscosity of u* solved together by symmetric Gauss-Seidel, the old pressure gradient in the predictor
//    and taken out again before the projection (an incremental pressure correction, a = eps rho/dt + beta
//    as above). No stability limit: max_courant is then an accuracy choice, and a DEM-bound CFD-DEM run
//    may take several DEM steps per gas step where the explicit limit allows one.
// Every buffer is allocated once. Because the same diagonal a appears in predictor and correction, a steady
// state satisfies the discrete momentum balance exactly (no splitting error): the packed-bed pressure drop
// is the drag law's.
// The viscous term keeps only eps mu lap u of div(eps tau): the grad(eps).tau part and the transposed
// stress are dropped, as in most CFD-DEM codes (their effect is small next to drag in a dense bed).
#include <array>
#include <optional>
#include <span>
#include <vector>

#include "cor/cfd/gas.hpp"
#include "cor/cfd/grid.hpp"
#include "cor/cfd/pressure.hpp"
#include "cor/common/thread_choice.hpp"

namespace cor::cfd {

enum class Convection { explicit_upwind, implicit_upwind };
// Beyond ~20 cells per step first-order backward Euler smears a spout's jet over the whole bed.
inline constexpr double kMaxImplicitCourant = 20;

struct SolverSettings {
  double pressure_tolerance = 1e-10;  // relative residual |r|/|b| of the pressure solve
  int pressure_max_iterations = 5000;
  Convection convection = Convection::explicit_upwind;
  double max_courant = 0.5;           // |u| dt / h, checked before each step: <= 1 explicit, <= 20 implicit
  // Implicit predictor: sweeps until the largest change of a sweep is below this fraction of max |u*|.
  double momentum_tolerance = 1e-6;
  int momentum_max_sweeps = 100;
  double min_void_fraction = 0.2;     // a void fraction below this (or above 1) is an input error
  Vec3 gravity{0, 0, -9.81};
  void validate() const;
};

// Interphase momentum exchange per cell, per unit mixture volume: the gas gets + beta (v_s - u), beta
// implicit. beta_velocity[a] holds beta * v_s[a] (the particles' velocity, weighted as beta is).
struct MomentumExchange {
  std::vector<double> beta;
  std::array<std::vector<double>, 3> beta_velocity;
  explicit MomentumExchange(const Grid& grid);
  void clear();
};

struct StepReport {
  long step = 0;
  int pressure_iterations = 0;
  double pressure_residual = 0;      // relative
  double courant = 0;                // of the velocity the step started from
  int momentum_sweeps = 0;           // symmetric Gauss-Seidel sweeps of the implicit predictor (0: explicit)
  double inflow_m3_s = 0, outflow_m3_s = 0;  // gas volume flows through bottom and top
  double max_continuity_residual_m3_s = 0;   // max over cells |div(eps u) V + V d(eps)/dt|
  // Wall time of the step's parts (steady clock): the momentum predictor (assembly and sweeps) and the
  // pressure solve (coarse levels' coefficients and the MG-CG iterations); the rest is assembly, correction
  // and the continuity check.
  double predictor_wall_s = 0, pressure_wall_s = 0;
};

class GasSolver {
 public:
  // Throws cor::Error on invalid properties, boundaries or settings. Starts from rest, p = outlet pressure,
  // eps = 1 everywhere.
  GasSolver(const Grid& grid, const GasProperties& gas, const Boundaries& boundaries, SolverSettings settings = {});

  // The void fraction at the end of the next step (particles have moved to their new positions). Its
  // change from the current one is the continuity source. Throws on a size mismatch or a value outside
  // [min_void_fraction, 1].
  void set_void_fraction(std::span<const double> eps);
  // The void fraction the particles have always had (start of a run): no continuity source.
  void initialise_void_fraction(std::span<const double> eps);
  // One fractional step. Throws cor::Error (state unchanged) when dt breaks the Courant or viscous limit
  // or the pressure solve does not converge (naming the step and the residual).
  StepReport step(double dt, const MomentumExchange* exchange = nullptr);

  // The largest dt allowed by the Courant limit at the current velocity and, for the explicit predictor, by
  // its viscous term.
  double max_stable_dt() const;

  const Grid& grid() const { return grid_; }
  double density() const { return density_; }
  double viscosity() const { return gas_.viscosity_Pa_s; }
  const std::vector<double>& void_fraction() const { return eps_; }
  const std::vector<double>& pressure() const { return p_; }
  const FaceField& velocity() const { return u_; }
  long steps() const { return steps_; }
  double time() const { return time_; }

  // Interstitial velocity at a cell centre (mean of the two faces per axis).
  Vec3 cell_velocity(const Index3& c) const;
  // Central-difference pressure gradient at a cell centre (one-sided at walls, to p_out at the top).
  Vec3 cell_pressure_gradient(const Index3& c) const;
  // Void fraction at a face: mean of the two cells, the adjacent cell's on the boundary.
  double face_void_fraction(int axis, const Index3& f) const;

 private:
  double neighbour_value(int axis, const Index3& f, size_t id, int along, int dir) const;
  double transverse_velocity(int axis, const Index3& f, int component) const;
  double explicit_terms(int axis, const Index3& f, size_t id) const;
  bool has_neighbour(int axis, const Index3& f, int along, int dir) const;
  double ghost_sign(int along, int dir) const;
  double pressure_difference_over_distance(int axis, const Index3& f, size_t below, size_t above,
                                           const std::vector<double>& p) const;
  int predict_implicit(double dt, const MomentumExchange* exchange);
  void assemble_momentum(int axis, double dt, const MomentumExchange* exchange);
  double momentum_sweep(int axis, bool forward);
  double face_mean(const std::vector<double>& per_cell, int axis, const Index3& f) const;
  double largest_velocity_over_h() const;  // max |u_a| / h_a over all faces
  void apply_inflow();
  void update_face_void_fraction();
  int predict(double dt, const MomentumExchange* exchange);
  void assemble_pressure_equation(double dt);
  void solve_pressure(StepReport& report);
  void correct_velocity();
  void measure_continuity(double dt, StepReport& report) const;

  Grid grid_;
  GasProperties gas_;
  Boundaries boundaries_;
  SolverSettings settings_;
  double density_ = 0;
  std::vector<double> inflow_;  // superficial velocity per bottom face
  std::vector<double> eps_, eps_previous_, p_;
  FaceField u_;
  // Per-step work, kept between steps so that a step allocates nothing: the predicted velocity u*, its
  // pressure coefficient d = eps / a, the face void fractions, the pressure equation's right-hand side and
  // the pressure being solved for (swapped with p_ once the solve converged).
  FaceField u_star_, d_, face_eps_;
  // The implicit predictor's equations a_c u = rhs + sum a_n u_n per unknown face (empty when explicit):
  // neighbour n = 2 along + (dir > 0), 0 where the neighbour is a ghost (folded into a_c). One face's
  // coefficients lie together (64 bytes, a cache line), per axis in the face order: a Gauss-Seidel sweep
  // reads one stream instead of eight arrays.
  struct alignas(64) FaceEquation {
    std::array<double, 6> neighbour;
    double rhs, inverse_centre;  // 1 / a_c
  };
  struct MomentumEquations {
    std::array<std::vector<FaceEquation>, 3> face;  // per axis
    explicit MomentumEquations(const Grid& grid);
  };
  std::optional<MomentumEquations> momentum_;
  std::vector<double> rhs_, p_next_;
  MultigridPressureSolver pressure_solver_;
  std::array<std::array<size_t, 3>, 3> face_stride_;  // index step of axis's face layout along each axis
  ThreadChoice predictor_choice_;  // one thread or all for the implicit predictor, by timing
  long steps_ = 0;
  double time_ = 0;
};

}  // namespace cor::cfd

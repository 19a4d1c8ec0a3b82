#include "cor/cfd/solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "cor/common/error.hpp"
#include "cor/common/threads.hpp"

namespace cor::cfd {

void SolverSettings::validate() const {
  if (!(pressure_tolerance > 0 && pressure_tolerance < 1))
    throw Error("solver: pressure_tolerance must lie in (0, 1), got " + std::to_string(pressure_tolerance));
  if (pressure_max_iterations < 1) throw Error("solver: pressure_max_iterations must be >= 1");
  const bool implicit = convection == Convection::implicit_upwind;
  const double courant_ceiling = implicit ? kMaxImplicitCourant : 1.0;
  if (!(max_courant > 0 && max_courant <= courant_ceiling))
    throw Error("solver: max_courant must lie in (0, " + std::to_string(courant_ceiling) + "] with the " +
                (implicit ? "implicit" : "explicit") + " predictor, got " + std::to_string(max_courant));
  if (!(momentum_tolerance > 0 && momentum_tolerance < 1))
    throw Error("solver: momentum_tolerance must lie in (0, 1), got " + std::to_string(momentum_tolerance));
  if (momentum_max_sweeps < 1) throw Error("solver: momentum_max_sweeps must be >= 1");
  if (!(min_void_fraction > 0 && min_void_fraction < 1))
    throw Error("solver: min_void_fraction must lie in (0, 1), got " + std::to_string(min_void_fraction));
}

GasSolver::MomentumEquations::MomentumEquations(const Grid& grid) {
  for (int axis = 0; axis < 3; ++axis) {
    const Index3 d = grid.face_dims(axis);
    face[axis].assign(static_cast<size_t>(d[0]) * d[1] * d[2], FaceEquation{});
  }
}

MomentumExchange::MomentumExchange(const Grid& grid) {
  beta.assign(grid.cell_count(), 0);
  for (auto& c : beta_velocity) c.assign(grid.cell_count(), 0);
}

void MomentumExchange::clear() {
  std::fill(beta.begin(), beta.end(), 0);
  for (auto& c : beta_velocity) std::fill(c.begin(), c.end(), 0);
}

namespace {

// The cells on either side of a face along its axis; on the boundary both are the one adjacent cell.
struct FaceCells {
  size_t below, above;
};

// fn(f, id, cells) for every face of `axis` with f[axis] in [from, to). Indices are stepped along each row
// of faces (x) rather than recomputed: this runs over every face several times per step.
template <class Fn>
void for_each_face_layer(const Grid& grid, int axis, int from, int to, Fn&& fn) {
  const Index3 d = grid.face_dims(axis);
  Index3 lo{0, 0, 0}, hi = d;
  lo[axis] = from;
  hi[axis] = to;
  const int last_cell = grid.n(axis) - 1;
  for (int k = lo[2]; k < hi[2]; ++k)
    for (int j = lo[1]; j < hi[1]; ++j) {
      Index3 f{lo[0], j, k};
      size_t id = grid.face(axis, f);
      if (axis == 0) {
        const size_t row = grid.cell(0, j, k);
        for (int i = lo[0]; i < hi[0]; ++i, ++id) {
          f[0] = i;
          fn(f, id, FaceCells{row + std::max(i - 1, 0), row + std::min(i, last_cell)});
        }
        continue;
      }
      Index3 below = f, above = f;
      below[axis] = std::max(f[axis] - 1, 0);
      above[axis] = std::min(f[axis], last_cell);
      FaceCells cells{grid.cell(below), grid.cell(above)};
      for (int i = lo[0]; i < hi[0]; ++i, ++id, ++cells.below, ++cells.above) {
        f[0] = i;
        fn(f, id, cells);
      }
    }
}

template <class Fn>
void for_each_face(const Grid& grid, int axis, Fn&& fn) {
  for_each_face_layer(grid, axis, 0, grid.n(axis) + 1, fn);
}

// Unknowns: interior faces of every axis, and the top (outlet) faces of z. Wall and inlet faces are fixed.
template <class Fn>
void for_each_unknown_face(const Grid& grid, int axis, Fn&& fn) {
  for_each_face_layer(grid, axis, 1, axis == 2 ? grid.n(2) + 1 : grid.n(axis), fn);
}

template <class Fn>
void for_each_cell(const Grid& grid, Fn&& fn) {
  for (int k = 0; k < grid.n(2); ++k)
    for (int j = 0; j < grid.n(1); ++j)
      for (int i = 0; i < grid.n(0); ++i) fn(Index3{i, j, k});
}

Index3 shifted(Index3 f, int axis, int by) {
  f[axis] += by;
  return f;
}

// Index steps of the face layout of each axis along each direction: [axis][along].
std::array<std::array<size_t, 3>, 3> face_strides(const Grid& grid) {
  std::array<std::array<size_t, 3>, 3> s;
  for (int axis = 0; axis < 3; ++axis) {
    const Index3 d = grid.face_dims(axis);
    s[axis] = {1, static_cast<size_t>(d[0]), static_cast<size_t>(d[0]) * d[1]};
  }
  return s;
}

Index3 cell_counts(const Grid& grid) { return {grid.n(0), grid.n(1), grid.n(2)}; }

// beta and beta v_s at a face: the mean of its two cells (none without an exchange).
std::pair<double, double> face_exchange(const MomentumExchange* exchange, int axis, FaceCells c) {
  if (!exchange) return {0.0, 0.0};
  return {0.5 * (exchange->beta[c.below] + exchange->beta[c.above]),
          0.5 * (exchange->beta_velocity[axis][c.below] + exchange->beta_velocity[axis][c.above])};
}

}  // namespace

GasSolver::GasSolver(const Grid& grid, const GasProperties& gas, const Boundaries& boundaries,
                     SolverSettings settings)
    : grid_(grid), gas_(gas), boundaries_(boundaries), settings_(settings), u_(grid), u_star_(grid), d_(grid),
      face_eps_(grid), pressure_solver_(cell_counts(grid)), face_stride_(face_strides(grid)),
      predictor_choice_(0, available_threads(0)) {
  gas_.validate();
  validate(boundaries_, grid_);
  settings_.validate();
  density_ = gas_.density_kg_m3();
  inflow_ = bottom_inflow(boundaries_, grid_);
  eps_.assign(grid_.cell_count(), 1.0);
  eps_previous_ = eps_;
  p_.assign(grid_.cell_count(), boundaries_.outlet_pressure_Pa);
  rhs_.assign(grid_.cell_count(), 0.0);
  p_next_ = p_;
  if (settings_.convection == Convection::implicit_upwind) momentum_.emplace(grid_);
  apply_inflow();
}

void GasSolver::set_void_fraction(std::span<const double> eps) {
  if (eps.size() != grid_.cell_count())
    throw Error("void fraction: " + std::to_string(eps.size()) + " values for " +
                std::to_string(grid_.cell_count()) + " cells");
  for (size_t c = 0; c < eps.size(); ++c)
    if (!(eps[c] >= settings_.min_void_fraction && eps[c] <= 1))
      throw Error("void fraction " + std::to_string(eps[c]) + " in cell " + std::to_string(c) +
                  " outside [" + std::to_string(settings_.min_void_fraction) + ", 1]");
  std::copy(eps.begin(), eps.end(), eps_.begin());
}

void GasSolver::initialise_void_fraction(std::span<const double> eps) {
  set_void_fraction(eps);
  eps_previous_ = eps_;
  apply_inflow();
}

double GasSolver::face_void_fraction(int axis, const Index3& f) const { return face_mean(eps_, axis, f); }

// Inlet faces carry the superficial velocity; the interstitial value stored is that over eps.
void GasSolver::apply_inflow() {
  for (int j = 0; j < grid_.n(1); ++j)
    for (int i = 0; i < grid_.n(0); ++i) {
      const Index3 f{i, j, 0};
      u_.component[2][grid_.face(2, f)] =
          inflow_[i + static_cast<size_t>(grid_.n(0)) * j] / face_void_fraction(2, f);
    }
}

void GasSolver::update_face_void_fraction() {
  for (int axis = 0; axis < 3; ++axis)
    for_each_face(grid_, axis, [&](const Index3&, size_t id, FaceCells c) {
      face_eps_.component[axis][id] = 0.5 * (eps_[c.below] + eps_[c.above]);
    });
}

// u_axis at the face `f` (index id) moved by dir (+-1) along `along`, with the ghost values of the
// boundaries: no-slip walls and the inlet (zero tangential velocity) mirror with a sign change, free-slip
// walls mirror, the outlet extrapolates with zero gradient.
double GasSolver::neighbour_value(int axis, const Index3& f, size_t id, int along, int dir) const {
  const std::vector<double>& u = u_.component[axis];
  if (has_neighbour(axis, f, along, dir)) {
    const size_t stride = face_stride_[axis][along];
    return u[dir > 0 ? id + stride : id - stride];
  }
  return ghost_sign(along, dir) * u[id];
}

// Whether the face of `axis` at f moved by dir along `along` exists (else the boundary's ghost stands in).
bool GasSolver::has_neighbour(int axis, const Index3& f, int along, int dir) const {
  const int g = f[along] + dir, last = along == axis ? grid_.n(along) : grid_.n(along) - 1;
  return g >= 0 && g <= last;
}

// The ghost value beyond a boundary is this sign times the face's own value (see neighbour_value).
double GasSolver::ghost_sign(int along, int dir) const {
  if (along == 2) return dir > 0 ? 1.0 : -1.0;
  const SideWall wall = along == 0 ? boundaries_.x_walls : boundaries_.y_walls;
  return wall == SideWall::free_slip ? 1.0 : -1.0;
}

// Velocity component `component` (!= axis) at face f of `axis`: mean of the four surrounding faces (two at
// the outlet, which has cells on one side only).
double GasSolver::transverse_velocity(int axis, const Index3& f, int component) const {
  const std::vector<double>& v = u_.component[component];
  const size_t lift = face_stride_[component][component], side = face_stride_[component][axis];
  const std::array<size_t, 3>& stride = face_stride_[component];
  const size_t first = f[0] * stride[0] + f[1] * stride[1] + f[2] * stride[2] - side;  // the face at f - e_axis
  const double below = v[first] + v[first + lift];
  if (f[axis] >= grid_.n(axis)) return 0.5 * below;
  return 0.25 * (below + v[first + side] + v[first + side + lift]);
}

// Per unit volume at face f of `axis`: -eps rho (u.grad) u + eps mu lap u + eps rho g.
double GasSolver::explicit_terms(int axis, const Index3& f, size_t id) const {
  const double u = u_.component[axis][id];
  double convection = 0, laplacian = 0;
  for (int b = 0; b < 3; ++b) {
    const double minus = neighbour_value(axis, f, id, b, -1), plus = neighbour_value(axis, f, id, b, +1);
    const double h = grid_.h(b);
    const double carrier = b == axis ? u : transverse_velocity(axis, f, b);
    convection += carrier * (carrier > 0 ? u - minus : plus - u) / h;  // first-order upwind
    laplacian += (plus - 2 * u + minus) / (h * h);
  }
  const double eps = face_eps_.component[axis][id];
  return eps * (-density_ * convection + gas_.viscosity_Pa_s * laplacian + density_ * settings_.gravity[axis]);
}

// A cell quantity at a face: mean of the two cells, the adjacent cell's on the boundary.
double GasSolver::face_mean(const std::vector<double>& per_cell, int axis, const Index3& f) const {
  const int below = std::max(f[axis] - 1, 0), above = std::min(f[axis], grid_.n(axis) - 1);
  Index3 a = f, b = f;
  a[axis] = below;
  b[axis] = above;
  return 0.5 * (per_cell[grid_.cell(a)] + per_cell[grid_.cell(b)]);
}

// u* = (eps rho u/dt + explicit + beta v_s) / a and d = eps / a, with a = eps rho/dt + beta, on the unknown
// faces; the fixed faces keep their velocity and d = 0 (no pressure coupling).
int GasSolver::predict(double dt, const MomentumExchange* exchange) {
  for (int axis = 0; axis < 3; ++axis) {
    std::copy(u_.component[axis].begin(), u_.component[axis].end(), u_star_.component[axis].begin());
    std::fill(d_.component[axis].begin(), d_.component[axis].end(), 0.0);
  }
  if (momentum_) return predict_implicit(dt, exchange);
  for (int axis = 0; axis < 3; ++axis) {
    for_each_unknown_face(grid_, axis, [&](const Index3& f, size_t id, FaceCells c) {
      const double eps = face_eps_.component[axis][id];
      const auto [beta, beta_v] = face_exchange(exchange, axis, c);
      const double a = eps * density_ / dt + beta;
      const double u = u_.component[axis][id];
      u_star_.component[axis][id] = (eps * density_ * u / dt + explicit_terms(axis, f, id) + beta_v) / a;
      d_.component[axis][id] = eps / a;
    });
  }
  return 0;
}

// (p_above - p_below) / distance at an unknown face (to p_out half a cell above the top centres).
double GasSolver::pressure_difference_over_distance(int axis, const Index3& f, size_t below, size_t above,
                                                    const std::vector<double>& p) const {
  const bool outlet = f[axis] == grid_.n(axis);
  const double p_above = outlet ? boundaries_.outlet_pressure_Pa : p[above];
  return (p_above - p[below]) / (outlet ? 0.5 * grid_.h(axis) : grid_.h(axis));
}

// Backward Euler for u* with the advecting velocities of the old field: per unknown face
//   a_c u* = eps rho u/dt + eps rho g + beta v_s - eps grad p_old + sum_n a_n u*_n,
//   a_c = eps rho/dt + beta + sum_n a_n (ghosts folded in), a_n = eps (rho max(+-carrier, 0)/h + mu/h^2),
// an M-matrix (diagonally dominant), so Gauss-Seidel converges for any dt.
void GasSolver::assemble_momentum(int axis, double dt, const MomentumExchange* exchange) {
  std::vector<FaceEquation>& equations = momentum_->face[axis];
  for_each_unknown_face(grid_, axis, [&](const Index3& f, size_t id, FaceCells c) {
    FaceEquation& e = equations[id];
    const double eps = face_eps_.component[axis][id];
    const auto [beta, beta_v] = face_exchange(exchange, axis, c);
    const double u = u_.component[axis][id];
    const double time_and_drag = eps * density_ / dt + beta;
    double centre = time_and_drag;
    for (int b = 0; b < 3; ++b) {
      const double carrier = b == axis ? u : transverse_velocity(axis, f, b);
      const double convection = eps * density_ / grid_.h(b), viscous = eps * gas_.viscosity_Pa_s / (grid_.h(b) * grid_.h(b));
      for (int dir : {-1, 1}) {
        const double a = convection * std::max(dir < 0 ? carrier : -carrier, 0.0) + viscous;
        const bool inside = has_neighbour(axis, f, b, dir);
        centre += inside ? a : a * (1 - ghost_sign(b, dir));
        e.neighbour[2 * b + (dir > 0)] = inside ? a : 0.0;
      }
    }
    e.inverse_centre = 1 / centre;
    e.rhs = eps * density_ * (u / dt + settings_.gravity[axis]) + beta_v -
            eps * pressure_difference_over_distance(axis, f, c.below, c.above, p_);
    // The correction's diagonal is the time and drag part only (incremental pressure correction): with the
    // full a_c (SIMPLE's d) a single correction per step overshoots once the neighbours dominate a_c.
    d_.component[axis][id] = eps / time_and_drag;
  });
}

// One Gauss-Seidel pass over the unknown faces of `axis`, in storage order or reversed; returns the largest
// change. A zero coefficient marks a ghost neighbour, whose index may lie outside the field.
double GasSolver::momentum_sweep(int axis, bool forward) {
  const std::vector<FaceEquation>& equations = momentum_->face[axis];
  std::vector<double>& u = u_star_.component[axis];
  const std::array<size_t, 3>& stride = face_stride_[axis];
  const Index3 dims = grid_.face_dims(axis);
  const int first = 1, end = axis == 2 ? grid_.n(2) + 1 : grid_.n(axis);  // unknown layers along axis
  Index3 lo{0, 0, 0}, hi = dims;
  lo[axis] = first;
  hi[axis] = end;
  auto order = [forward](int t, int a, int b) { return forward ? a + t : b - 1 - t; };
  double largest_change = 0;
  for (int tk = 0; tk < hi[2] - lo[2]; ++tk)
    for (int tj = 0; tj < hi[1] - lo[1]; ++tj)
      for (int ti = 0; ti < hi[0] - lo[0]; ++ti) {
        const Index3 f{order(ti, lo[0], hi[0]), order(tj, lo[1], hi[1]), order(tk, lo[2], hi[2])};
        const size_t id = f[0] * stride[0] + f[1] * stride[1] + f[2] * stride[2];
        const FaceEquation& e = equations[id];
        // The row neighbours last: one of them was updated just before, and the sweep is a chain of such
        // dependencies (latency-bound), so the terms that do not wait for it are summed first and the
        // division is a multiplication by the stored 1/a_c.
        double sum = e.rhs;
        for (int b = 1; b < 3; ++b) {
          const double below = e.neighbour[2 * b], above = e.neighbour[2 * b + 1];
          if (below != 0) sum += below * u[id - stride[b]];
          if (above != 0) sum += above * u[id + stride[b]];
        }
        if (forward) {
          if (e.neighbour[1] != 0) sum += e.neighbour[1] * u[id + 1];
          if (e.neighbour[0] != 0) sum += e.neighbour[0] * u[id - 1];
        } else {
          if (e.neighbour[0] != 0) sum += e.neighbour[0] * u[id - 1];
          if (e.neighbour[1] != 0) sum += e.neighbour[1] * u[id + 1];
        }
        const double next = sum * e.inverse_centre;
        largest_change = std::max(largest_change, std::abs(next - u[id]));
        u[id] = next;
      }
  return largest_change;
}

// Symmetric Gauss-Seidel per component until the largest change of a sweep is below momentum_tolerance of
// the largest old speed, then the old pressure gradient is taken out of u* again (u* + d grad p_old), so
// that the projection solves for the whole new pressure as with the explicit predictor. Returns the most
// sweeps one component took. The three components' equations are independent (the carriers are the old
// field's), so they are assembled and solved side by side on up to three threads, each in its own storage
// order: the result is the same for any thread count. The thread count is chosen by timing (ThreadChoice).
int GasSolver::predict_implicit(double dt, const MomentumExchange* exchange) {
  double scale = 0;
  for (const auto& component : u_.component)
    for (double v : component) scale = std::max(scale, std::abs(v));
  const double tolerance = settings_.momentum_tolerance * std::max(scale, std::numeric_limits<double>::min());
  std::array<int, 3> sweeps{};
  std::array<double, 3> change{};
  const int team = std::min(predictor_choice_.begin(), 3);
#pragma omp parallel for num_threads(team) schedule(dynamic, 1) if (team > 1)
  for (int axis = 0; axis < 3; ++axis) {
    assemble_momentum(axis, dt, exchange);
    do {
      change[axis] = std::max(momentum_sweep(axis, true), momentum_sweep(axis, false));
      ++sweeps[axis];
    } while (change[axis] > tolerance && sweeps[axis] < settings_.momentum_max_sweeps);
    for_each_unknown_face(grid_, axis, [&](const Index3& f, size_t id, FaceCells c) {
      u_star_.component[axis][id] += d_.component[axis][id] * pressure_difference_over_distance(axis, f, c.below, c.above, p_);
    });
  }
  predictor_choice_.done();
  for (int axis = 0; axis < 3; ++axis)
    if (change[axis] > tolerance || !std::isfinite(change[axis]))
      throw Error("momentum predictor did not converge at step " + std::to_string(steps_ + 1) + " (t = " +
                  std::to_string(time_) + " s): axis " + std::to_string(axis) + " still changed by " +
                  std::to_string(change[axis]) + " m/s after " + std::to_string(sweeps[axis]) + " sweeps (tolerance " +
                  std::to_string(tolerance) + " m/s)");
  return *std::max_element(sweeps.begin(), sweeps.end());
}

// The pressure equation's face coefficients A eps d / distance (distance h between centres, h/2 from the top
// centres to the outlet, where p = p_out: its term moves to the right-hand side) and the right-hand side
// -(net outflow of eps u*) - V d(eps)/dt. Fixed faces have d = 0: no coupling, as the operator's Neumann faces.
void GasSolver::assemble_pressure_equation(double dt) {
  for_each_cell(grid_, [&](const Index3& c) {
    const size_t id = grid_.cell(c);
    double net_outflow = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const size_t lower = grid_.face(axis, c), upper = lower + face_stride_[axis][axis];
      const std::vector<double>& eps = face_eps_.component[axis];
      const std::vector<double>& u = u_star_.component[axis];
      net_outflow += grid_.face_area(axis) * (eps[upper] * u[upper] - eps[lower] * u[lower]);
    }
    rhs_[id] = -net_outflow - grid_.cell_volume() * (eps_[id] - eps_previous_[id]) / dt;
  });
  auto& k = pressure_solver_.face_coefficients();
  for (int axis = 0; axis < 3; ++axis) {
    const double per_distance = grid_.face_area(axis) / grid_.h(axis);
    for (size_t id = 0; id < k[axis].size(); ++id)
      k[axis][id] = per_distance * face_eps_.component[axis][id] * d_.component[axis][id];
  }
  for_each_face_layer(grid_, 2, grid_.n(2), grid_.n(2) + 1, [&](const Index3&, size_t id, FaceCells c) {
    k[2][id] *= 2;  // half a cell to the outlet
    rhs_[c.below] += k[2][id] * boundaries_.outlet_pressure_Pa;
  });
}

void GasSolver::solve_pressure(StepReport& report) {
  try {
    pressure_solver_.update();
  } catch (const Error& e) {
    throw Error("pressure solve at step " + std::to_string(steps_ + 1) + ": " + e.what());
  }
  std::copy(p_.begin(), p_.end(), p_next_.begin());  // warm start
  const PressureSolveResult r =
      pressure_solver_.solve(rhs_, p_next_, settings_.pressure_tolerance, settings_.pressure_max_iterations);
  report.pressure_iterations = r.iterations;
  report.pressure_residual = r.relative_residual;
  const bool finite = std::all_of(p_next_.begin(), p_next_.end(), [](double v) { return std::isfinite(v); });
  if (!r.converged || !finite)
    throw Error("pressure solve diverged at step " + std::to_string(steps_ + 1) + " (t = " + std::to_string(time_) +
                " s): relative residual " + std::to_string(r.relative_residual) + " after " +
                std::to_string(r.iterations) + " iterations (tolerance " +
                std::to_string(settings_.pressure_tolerance) + ")");
}

// u = u* - d grad p on the unknown faces, with the solved pressure p_next_.
void GasSolver::correct_velocity() {
  for (int axis = 0; axis < 3; ++axis)
    for_each_unknown_face(grid_, axis, [&](const Index3& f, size_t id, FaceCells c) {
      u_star_.component[axis][id] -= d_.component[axis][id] * pressure_difference_over_distance(axis, f, c.below, c.above, p_next_);
    });
}

double GasSolver::largest_velocity_over_h() const {
  double c = 0;
  for (int axis = 0; axis < 3; ++axis) {
    double largest = 0;
    for (double u : u_.component[axis]) largest = std::max(largest, std::abs(u));
    c = std::max(c, largest / grid_.h(axis));
  }
  return c;
}

double GasSolver::max_stable_dt() const {
  const double c1 = largest_velocity_over_h();
  const double convective = c1 > 0 ? settings_.max_courant / c1 : std::numeric_limits<double>::infinity();
  if (momentum_) return convective;
  double inverse_h2 = 0;
  for (int a = 0; a < 3; ++a) inverse_h2 += 1 / (grid_.h(a) * grid_.h(a));
  // Explicit diffusion is stable for nu dt sum(2/h^2) <= 1.
  const double viscous = density_ / (2 * gas_.viscosity_Pa_s * inverse_h2);
  return std::min(convective, viscous);
}

void GasSolver::measure_continuity(double dt, StepReport& report) const {
  report.max_continuity_residual_m3_s = 0;
  for_each_cell(grid_, [&](const Index3& c) {
    const size_t id = grid_.cell(c);
    double net = grid_.cell_volume() * (eps_[id] - eps_previous_[id]) / dt;
    for (int axis = 0; axis < 3; ++axis) {
      const size_t lower = grid_.face(axis, c), upper = lower + face_stride_[axis][axis];
      const std::vector<double>& eps = face_eps_.component[axis];
      const std::vector<double>& u = u_.component[axis];
      net += grid_.face_area(axis) * (eps[upper] * u[upper] - eps[lower] * u[lower]);
    }
    report.max_continuity_residual_m3_s = std::max(report.max_continuity_residual_m3_s, std::abs(net));
  });
  report.inflow_m3_s = report.outflow_m3_s = 0;
  const double area = grid_.face_area(2);
  for (int j = 0; j < grid_.n(1); ++j)
    for (int i = 0; i < grid_.n(0); ++i) {
      const size_t bottom = grid_.face(2, {i, j, 0}), top = grid_.face(2, {i, j, grid_.n(2)});
      report.inflow_m3_s += area * face_eps_.component[2][bottom] * u_.component[2][bottom];
      report.outflow_m3_s += area * face_eps_.component[2][top] * u_.component[2][top];
    }
}

StepReport GasSolver::step(double dt, const MomentumExchange* exchange) {
  if (!(dt > 0) || !std::isfinite(dt)) throw Error("gas step: dt must be positive and finite");
  StepReport report;
  report.step = steps_ + 1;
  apply_inflow();  // the inlet's interstitial velocity follows the new void fraction
  report.courant = largest_velocity_over_h() * dt;
  const double limit = max_stable_dt();
  if (dt > limit * (1 + 1e-12))
    throw Error("gas step " + std::to_string(report.step) + ": dt = " + std::to_string(dt) +
                " s exceeds the stable limit " + std::to_string(limit) + " s (Courant " +
                std::to_string(report.courant) + ", limit " + std::to_string(settings_.max_courant) +
                (momentum_ ? ")" : ", or the explicit viscous limit)"));
  using Clock = std::chrono::steady_clock;
  auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  update_face_void_fraction();
  const auto t0 = Clock::now();
  report.momentum_sweeps = predict(dt, exchange);
  const auto t1 = Clock::now();
  assemble_pressure_equation(dt);
  const auto t2 = Clock::now();
  solve_pressure(report);
  report.predictor_wall_s = seconds(t0, t1);
  report.pressure_wall_s = seconds(t2, Clock::now());
  correct_velocity();
  std::swap(u_, u_star_);
  std::swap(p_, p_next_);
  measure_continuity(dt, report);
  eps_previous_ = eps_;
  ++steps_;
  time_ += dt;
  return report;
}

Vec3 GasSolver::cell_velocity(const Index3& c) const {
  Vec3 v;
  for (int a = 0; a < 3; ++a)
    v[a] = 0.5 * (u_.component[a][grid_.face(a, c)] + u_.component[a][grid_.face(a, shifted(c, a, 1))]);
  return v;
}

Vec3 GasSolver::cell_pressure_gradient(const Index3& c) const {
  Vec3 g;
  for (int a = 0; a < 3; ++a) {
    const double here = p_[grid_.cell(c)];
    const bool has_below = c[a] > 0, has_above = c[a] < grid_.n(a) - 1;
    const double below = has_below ? p_[grid_.cell(shifted(c, a, -1))] : here;
    double above = has_above ? p_[grid_.cell(shifted(c, a, 1))] : here;
    double span = (has_below + has_above) * grid_.h(a);
    if (a == 2 && !has_above) {  // the outlet pressure sits half a cell above the top centres
      above = boundaries_.outlet_pressure_Pa;
      span = (has_below ? 1.0 : 0.0) * grid_.h(a) + 0.5 * grid_.h(a);
    }
    g[a] = span > 0 ? (above - below) / span : 0;
  }
  return g;
}

}  // namespace cor::cfd

#include "cor/cfd/solver.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/OrderingMethods>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

void SolverSettings::validate() const {
  if (!(pressure_tolerance > 0 && pressure_tolerance < 1))
    throw Error("solver: pressure_tolerance must lie in (0, 1), got " + std::to_string(pressure_tolerance));
  if (pressure_max_iterations < 1) throw Error("solver: pressure_max_iterations must be >= 1");
  if (!(max_courant > 0 && max_courant <= 1))
    throw Error("solver: max_courant must lie in (0, 1], got " + std::to_string(max_courant));
  if (!(min_void_fraction > 0 && min_void_fraction < 1))
    throw Error("solver: min_void_fraction must lie in (0, 1), got " + std::to_string(min_void_fraction));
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

// Calls fn(f) for every face of `axis`.
template <class Fn>
void for_each_face(const Grid& grid, int axis, Fn&& fn) {
  const Index3 d = grid.face_dims(axis);
  for (int k = 0; k < d[2]; ++k)
    for (int j = 0; j < d[1]; ++j)
      for (int i = 0; i < d[0]; ++i) fn(Index3{i, j, k});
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

}  // namespace

GasSolver::GasSolver(const Grid& grid, const GasProperties& gas, const Boundaries& boundaries,
                     SolverSettings settings)
    : grid_(grid), gas_(gas), boundaries_(boundaries), settings_(settings), u_(grid) {
  gas_.validate();
  validate(boundaries_, grid_);
  settings_.validate();
  density_ = gas_.density_kg_m3();
  inflow_ = bottom_inflow(boundaries_, grid_);
  eps_.assign(grid_.cell_count(), 1.0);
  eps_previous_ = eps_;
  p_.assign(grid_.cell_count(), boundaries_.outlet_pressure_Pa);
  apply_inflow();
}

void GasSolver::set_void_fraction(std::vector<double> eps) {
  if (eps.size() != grid_.cell_count())
    throw Error("void fraction: " + std::to_string(eps.size()) + " values for " +
                std::to_string(grid_.cell_count()) + " cells");
  for (size_t c = 0; c < eps.size(); ++c)
    if (!(eps[c] >= settings_.min_void_fraction && eps[c] <= 1))
      throw Error("void fraction " + std::to_string(eps[c]) + " in cell " + std::to_string(c) +
                  " outside [" + std::to_string(settings_.min_void_fraction) + ", 1]");
  eps_ = std::move(eps);
}

void GasSolver::initialise_void_fraction(std::vector<double> eps) {
  set_void_fraction(std::move(eps));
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

// Unknowns: interior faces of every axis, and the top (outlet) faces of z. Wall and inlet faces are fixed.
bool GasSolver::is_unknown_face(int axis, const Index3& f) const {
  if (f[axis] > 0 && f[axis] < grid_.n(axis)) return true;
  return axis == 2 && f[2] == grid_.n(2);
}

// u_axis at the face `f` moved by dir (+-1) along `along`, with the ghost values of the boundaries:
// no-slip walls and the inlet (zero tangential velocity) mirror with a sign change, free-slip walls mirror,
// the outlet extrapolates with zero gradient.
double GasSolver::neighbour_value(int axis, const Index3& f, int along, int dir) const {
  const std::vector<double>& u = u_.component[axis];
  const double self = u[grid_.face(axis, f)];
  const Index3 g = shifted(f, along, dir);
  const int last = along == axis ? grid_.n(along) : grid_.n(along) - 1;
  if (g[along] >= 0 && g[along] <= last) return u[grid_.face(axis, g)];
  if (along == 2) return dir > 0 ? self : -self;
  const SideWall wall = along == 0 ? boundaries_.x_walls : boundaries_.y_walls;
  return wall == SideWall::free_slip ? self : -self;
}

// Velocity component `component` (!= axis) at face f of `axis`: mean of the four surrounding faces.
double GasSolver::transverse_velocity(int axis, const Index3& f, int component) const {
  const std::vector<double>& v = u_.component[component];
  double sum = 0;
  int count = 0;
  for (int side = -1; side <= 0; ++side) {
    const int cell_along_axis = f[axis] + side;
    if (cell_along_axis < 0 || cell_along_axis >= grid_.n(axis)) continue;
    for (int lift = 0; lift <= 1; ++lift) {
      Index3 g = f;
      g[axis] = cell_along_axis;
      g[component] = f[component] + lift;
      sum += v[grid_.face(component, g)];
      ++count;
    }
  }
  return sum / count;
}

// Per unit volume at face f of `axis`: -eps rho (u.grad) u + eps mu lap u + eps rho g.
double GasSolver::explicit_terms(int axis, const Index3& f) const {
  const double u = u_.component[axis][grid_.face(axis, f)];
  double convection = 0, laplacian = 0;
  for (int b = 0; b < 3; ++b) {
    const double minus = neighbour_value(axis, f, b, -1), plus = neighbour_value(axis, f, b, +1);
    const double h = grid_.h(b);
    const double carrier = b == axis ? u : transverse_velocity(axis, f, b);
    convection += carrier * (carrier > 0 ? u - minus : plus - u) / h;  // first-order upwind
    laplacian += (plus - 2 * u + minus) / (h * h);
  }
  const double eps = face_void_fraction(axis, f);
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

// u* = (eps rho u/dt + explicit + beta v_s) / a and d = eps / a, with a = eps rho/dt + beta.
void GasSolver::predict(double dt, const MomentumExchange* exchange, FaceField& u_star, FaceField& d) const {
  for (int axis = 0; axis < 3; ++axis)
    for_each_face(grid_, axis, [&](const Index3& f) {
      const size_t id = grid_.face(axis, f);
      if (!is_unknown_face(axis, f)) {
        u_star.component[axis][id] = u_.component[axis][id];
        d.component[axis][id] = 0;
        return;
      }
      const double eps = face_void_fraction(axis, f);
      double beta = 0, beta_v = 0;
      if (exchange) {
        beta = face_mean(exchange->beta, axis, f);
        beta_v = face_mean(exchange->beta_velocity[axis], axis, f);
      }
      const double a = eps * density_ / dt + beta;
      const double u = u_.component[axis][id];
      u_star.component[axis][id] = (eps * density_ * u / dt + explicit_terms(axis, f) + beta_v) / a;
      d.component[axis][id] = eps / a;
    });
}

namespace {

// The pressure-coupling coefficient of a face, A eps d / distance (distance h, or h/2 to the outlet).
double coupling(const Grid& grid, int axis, double eps, double d, double distance) {
  return grid.face_area(axis) * eps * d / distance;
}

}  // namespace

void GasSolver::project(double dt, FaceField& u_star, const FaceField& d, StepReport& report) {
  const size_t n = grid_.cell_count();
  Eigen::VectorXd rhs(n);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(7 * n);
  std::vector<double> diagonal(n, 0);
  for_each_cell(grid_, [&](const Index3& c) {
    const size_t id = grid_.cell(c);
    double net_outflow = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const Index3 lower = c, upper = shifted(c, axis, 1);
      net_outflow += grid_.face_area(axis) * (face_void_fraction(axis, upper) * u_star.component[axis][grid_.face(axis, upper)] -
                                              face_void_fraction(axis, lower) * u_star.component[axis][grid_.face(axis, lower)]);
    }
    rhs[id] = -net_outflow - grid_.cell_volume() * (eps_[id] - eps_previous_[id]) / dt;
  });
  for (int axis = 0; axis < 3; ++axis)
    for_each_face(grid_, axis, [&](const Index3& f) {
      if (!is_unknown_face(axis, f)) return;
      const double eps = face_void_fraction(axis, f), df = d.component[axis][grid_.face(axis, f)];
      const size_t below = grid_.cell(shifted(f, axis, -1));
      if (f[axis] == grid_.n(axis)) {  // the outlet: p = p_out half a cell above the top centres
        const double c = coupling(grid_, axis, eps, df, 0.5 * grid_.h(axis));
        diagonal[below] += c;
        rhs[below] += c * boundaries_.outlet_pressure_Pa;
        return;
      }
      const size_t above = grid_.cell(f);
      const double c = coupling(grid_, axis, eps, df, grid_.h(axis));
      diagonal[below] += c;
      diagonal[above] += c;
      entries.emplace_back(below, above, -c);
      entries.emplace_back(above, below, -c);
    });
  for (size_t id = 0; id < n; ++id) entries.emplace_back(id, id, diagonal[id]);
  Eigen::SparseMatrix<double> matrix(n, n);
  matrix.setFromTriplets(entries.begin(), entries.end());

  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                           Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::NaturalOrdering<int>>>
      cg;
  cg.setTolerance(settings_.pressure_tolerance);
  cg.setMaxIterations(settings_.pressure_max_iterations);
  cg.compute(matrix);
  if (cg.info() != Eigen::Success)
    throw Error("pressure solve at step " + std::to_string(steps_ + 1) + ": the incomplete Cholesky factorisation failed");
  const Eigen::VectorXd guess = Eigen::Map<const Eigen::VectorXd>(p_.data(), n);
  const Eigen::VectorXd p = cg.solveWithGuess(rhs, guess);
  report.pressure_iterations = static_cast<int>(cg.iterations());
  report.pressure_residual = cg.error();
  if (cg.info() != Eigen::Success || !p.allFinite())
    throw Error("pressure solve diverged at step " + std::to_string(steps_ + 1) + " (t = " + std::to_string(time_) +
                " s): relative residual " + std::to_string(cg.error()) + " after " + std::to_string(cg.iterations()) +
                " iterations (tolerance " + std::to_string(settings_.pressure_tolerance) + ")");

  for (int axis = 0; axis < 3; ++axis)
    for_each_face(grid_, axis, [&](const Index3& f) {
      if (!is_unknown_face(axis, f)) return;
      const size_t id = grid_.face(axis, f);
      const double p_below = p[grid_.cell(shifted(f, axis, -1))];
      const bool outlet = f[axis] == grid_.n(axis);
      const double p_above = outlet ? boundaries_.outlet_pressure_Pa : p[grid_.cell(f)];
      const double distance = outlet ? 0.5 * grid_.h(axis) : grid_.h(axis);
      u_star.component[axis][id] -= d.component[axis][id] * (p_above - p_below) / distance;
    });
  std::copy(p.data(), p.data() + n, p_.begin());
}

double GasSolver::courant(double dt) const {
  double c = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (double u : u_.component[axis]) c = std::max(c, std::abs(u) * dt / grid_.h(axis));
  return c;
}

double GasSolver::max_stable_dt() const {
  const double c1 = courant(1.0);
  const double convective = c1 > 0 ? settings_.max_courant / c1 : std::numeric_limits<double>::infinity();
  double inverse_h2 = 0;
  for (int a = 0; a < 3; ++a) inverse_h2 += 1 / (grid_.h(a) * grid_.h(a));
  // Explicit diffusion is stable for nu dt sum(2/h^2) <= 1.
  const double viscous = density_ / (2 * gas_.viscosity_Pa_s * inverse_h2);
  return std::min(convective, viscous);
}

void GasSolver::measure_continuity(double dt, StepReport& report) const {
  report.max_continuity_residual_m3_s = 0;
  for_each_cell(grid_, [&](const Index3& c) {
    double net = grid_.cell_volume() * (eps_[grid_.cell(c)] - eps_previous_[grid_.cell(c)]) / dt;
    for (int axis = 0; axis < 3; ++axis) {
      const Index3 upper = shifted(c, axis, 1);
      net += grid_.face_area(axis) * (face_void_fraction(axis, upper) * u_.component[axis][grid_.face(axis, upper)] -
                                      face_void_fraction(axis, c) * u_.component[axis][grid_.face(axis, c)]);
    }
    report.max_continuity_residual_m3_s = std::max(report.max_continuity_residual_m3_s, std::abs(net));
  });
  report.inflow_m3_s = report.outflow_m3_s = 0;
  const double area = grid_.face_area(2);
  for (int j = 0; j < grid_.n(1); ++j)
    for (int i = 0; i < grid_.n(0); ++i) {
      const Index3 bottom{i, j, 0}, top{i, j, grid_.n(2)};
      report.inflow_m3_s += area * face_void_fraction(2, bottom) * u_.component[2][grid_.face(2, bottom)];
      report.outflow_m3_s += area * face_void_fraction(2, top) * u_.component[2][grid_.face(2, top)];
    }
}

StepReport GasSolver::step(double dt, const MomentumExchange* exchange) {
  if (!(dt > 0) || !std::isfinite(dt)) throw Error("gas step: dt must be positive and finite");
  StepReport report;
  report.step = steps_ + 1;
  apply_inflow();  // the inlet's interstitial velocity follows the new void fraction
  report.courant = courant(dt);
  const double limit = max_stable_dt();
  if (dt > limit * (1 + 1e-12))
    throw Error("gas step " + std::to_string(report.step) + ": dt = " + std::to_string(dt) +
                " s exceeds the stable limit " + std::to_string(limit) + " s (Courant " +
                std::to_string(report.courant) + ", limit " + std::to_string(settings_.max_courant) +
                ", or the explicit viscous limit)");
  FaceField u_star(grid_), d(grid_);
  predict(dt, exchange, u_star, d);
  project(dt, u_star, d, report);
  u_ = std::move(u_star);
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

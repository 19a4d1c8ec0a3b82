#include "cor/cfd/pressure.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cor/common/error.hpp"
#include "cor/common/threads.hpp"

namespace cor::cfd {

namespace {

// Levels with fewer cells run on one thread: a parallel loop over a few thousand cells costs more in
// fork/join than it saves (measured on the 2-core machine: bench_cfd_gas_step).
constexpr size_t kMinCellsForThreads = 4096;


size_t face_index(const Index3& n, int axis, int i, int j, int k) {
  Index3 d = n;
  ++d[axis];
  return (static_cast<size_t>(k) * d[1] + j) * d[0] + i;
}

size_t cell_index(const Index3& n, int i, int j, int k) { return (static_cast<size_t>(k) * n[1] + j) * n[0] + i; }

size_t cell_count(const Index3& n) { return static_cast<size_t>(n[0]) * n[1] * n[2]; }

// Children of coarse cell `coarse` along an axis of `fine_cells` fine cells: 2 coarse, and 2 coarse + 1 if it exists.
int children(int coarse, int fine_cells) { return std::min(2 * coarse + 2, fine_cells) - 2 * coarse; }

// The first cell of a row (j, k) of a level: its padded index and the indices of its lower x, y and z faces;
// along the row each advances by one. The upper faces are fx + 1, fy + n[0], fz + n[0] n[1].
struct Row {
  size_t cell, fx, fy, fz;
};

Row row_at(const Index3& n, int j, int k) {
  return {(static_cast<size_t>(k + 1) * (n[1] + 2) + (j + 1)) * (static_cast<size_t>(n[0]) + 2) + 1,
          face_index(n, 0, 0, j, k), face_index(n, 1, 0, j, k), face_index(n, 2, 0, j, k)};
}

template <class Fn>
void for_each_row(const Index3& n, Fn&& fn) {
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j) fn(row_at(n, j, k), j, k);
}

// The same, the planes k shared among `threads` threads (static blocks). fn must not throw.
template <class Fn>
void for_each_row_parallel(const Index3& n, int threads, Fn&& fn) {
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1)
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j) fn(row_at(n, j, k), j, k);
}

// sum over all rows of fn(row) (a row's own sum), in parallel over the planes k: each plane's sum is
// stored and the planes are added in order, so the result does not depend on the thread count.
template <class Fn>
double sum_rows(const Index3& n, int threads, std::vector<double>& plane_sums, Fn&& fn) {
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1)
  for (int k = 0; k < n[2]; ++k) {
    double s = 0;
    for (int j = 0; j < n[1]; ++j) s += fn(row_at(n, j, k));
    plane_sums[k] = s;
  }
  double total = 0;
  for (int k = 0; k < n[2]; ++k) total += plane_sums[k];
  return total;
}

}  // namespace

MultigridPressureSolver::Level MultigridPressureSolver::make_level(const Index3& n) {
  Level level;
  level.n = n;
  for (int a = 0; a < 3; ++a) {
    Index3 d = n;
    ++d[a];
    level.k[a].assign(cell_count(d), 0.0);
  }
  level.diagonal.assign(level.padded_size(), 0.0);
  level.inverse_diagonal.assign(level.padded_size(), 0.0);
  level.x.assign(level.padded_size(), 0.0);
  level.b.assign(level.padded_size(), 0.0);
  level.stride_y = static_cast<size_t>(n[0]) + 2;
  level.stride_z = level.stride_y * (static_cast<size_t>(n[1]) + 2);
  return level;
}

MultigridPressureSolver::MultigridPressureSolver(const Index3& cells, int smoothing_sweeps, int threads)
    : sweeps_(smoothing_sweeps) {
  for (int a = 0; a < 3; ++a)
    if (cells[a] < 1) throw Error("pressure solver: cell counts must be >= 1");
  if (sweeps_ < 1) throw Error("pressure solver: smoothing_sweeps must be >= 1");
  if (threads < 0) throw Error("pressure solver: threads must be >= 0 (0: all cores)");
  threads_ = available_threads(threads);
  choice_ = ThreadChoice(threads, threads_);
  levels_.push_back(make_level(cells));
  while (cell_count(levels_.back().n) > static_cast<size_t>(kCoarsestCells)) {
    Index3 coarse = levels_.back().n;
    for (int& c : coarse) c = (c + 1) / 2;
    levels_.push_back(make_level(coarse));
  }
  const size_t m = cell_count(levels_.back().n);
  coarsest_factor_.assign(m * m, 0.0);
  coarsest_work_.assign(m, 0.0);
  for (auto* v : {&r_, &z_, &q_, &direction_, &x_}) v->assign(levels_.front().padded_size(), 0.0);
  plane_sums_.assign(static_cast<size_t>(cells[2]), 0.0);
  set_active_threads(threads_);
}

// Coarse face = the fine faces it covers, summed (the conductance through the same area), times the fine
// over the coarse distance between the centres on either side (a boundary face: centre to face).
void MultigridPressureSolver::build_coarse_coefficients(const Level& fine, Level& coarse) {
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;  // the two transverse axes
    Index3 d = coarse.n;
    ++d[a];
    Index3 F{};
    for (F[2] = 0; F[2] < d[2]; ++F[2])
      for (F[1] = 0; F[1] < d[1]; ++F[1])
        for (F[0] = 0; F[0] < d[0]; ++F[0]) {
          const int along = F[a];
          const int below = along > 0 ? children(along - 1, fine.n[a]) : 0;
          const int above = along < coarse.n[a] ? children(along, fine.n[a]) : 0;
          const double ratio = (below > 0 && above > 0) ? 2.0 / (below + above) : 1.0 / std::max(below, above);
          double sum = 0;
          Index3 f{};
          f[a] = std::min(2 * along, fine.n[a]);
          for (int db = 0; db < children(F[b], fine.n[b]); ++db)
            for (int dc = 0; dc < children(F[c], fine.n[c]); ++dc) {
              f[b] = 2 * F[b] + db;
              f[c] = 2 * F[c] + dc;
              sum += fine.k[a][face_index(fine.n, a, f[0], f[1], f[2])];
            }
          coarse.k[a][face_index(coarse.n, a, F[0], F[1], F[2])] = ratio * sum;
        }
  }
}

void MultigridPressureSolver::compute_inverse_diagonal(Level& level) {
  const Index3& n = level.n;
  const size_t up_y = static_cast<size_t>(n[0]), up_z = static_cast<size_t>(n[0]) * n[1];
  for_each_row(n, [&](const Row& row, int j, int k) {
    for (int i = 0; i < n[0]; ++i) {
      const double diagonal = level.k[0][row.fx + i] + level.k[0][row.fx + i + 1] + level.k[1][row.fy + i] +
                              level.k[1][row.fy + i + up_y] + level.k[2][row.fz + i] + level.k[2][row.fz + i + up_z];
      if (!(diagonal > 0))
        throw Error("pressure solver: cell (" + std::to_string(i) + ", " + std::to_string(j) + ", " + std::to_string(k) +
                    ") has no face coupling (diagonal " + std::to_string(diagonal) + ")");
      level.diagonal[row.cell + i] = diagonal;
      level.inverse_diagonal[row.cell + i] = 1 / diagonal;
    }
  });
}

void MultigridPressureSolver::update() {
  for (size_t l = 0; l < levels_.size(); ++l) {
    if (l > 0) build_coarse_coefficients(levels_[l - 1], levels_[l]);
    compute_inverse_diagonal(levels_[l]);
  }
  factorise_coarsest();
}

namespace {

// sum over the six faces of k_f x_neighbour, for the cell `i` of a row.
struct Stencil {
  const double *kx, *ky, *kz;
  size_t up_y, up_z, stride_y, stride_z;
  double neighbours(const Row& row, int i, const double* x) const {
    const size_t c = row.cell + i;
    return kx[row.fx + i] * x[c - 1] + kx[row.fx + i + 1] * x[c + 1] + ky[row.fy + i] * x[c - stride_y] +
           ky[row.fy + i + up_y] * x[c + stride_y] + kz[row.fz + i] * x[c - stride_z] +
           kz[row.fz + i + up_z] * x[c + stride_z];
  }
};

// The level type is private to the solver; a template sees its (public) members without naming it.
template <class Level>
Stencil stencil_of(const Level& level) {
  const size_t up_y = static_cast<size_t>(level.n[0]);
  return {level.k[0].data(), level.k[1].data(), level.k[2].data(), up_y, up_y * level.n[1], level.stride_y,
          level.stride_z};
}

}  // namespace

void MultigridPressureSolver::apply_level(const Level& level, const std::vector<double>& x, std::vector<double>& y) {
  const Stencil s = stencil_of(level);
  for_each_row_parallel(level.n, level.threads, [&](const Row& row, int, int) {
    for (int i = 0; i < level.n[0]; ++i)
      y[row.cell + i] = x[row.cell + i] * level.diagonal[row.cell + i] - s.neighbours(row, i, x.data());
  });
}

// One colour of red-black Gauss-Seidel: the cells with i + j + k of the colour's parity, each updated from
// its six neighbours, which all have the other colour. So the cells of one colour are independent: any
// order and any thread count give the same result. With zero_start the other colour's x counts as zero (the
// first half-sweep of a V-cycle from a zero guess): x = b / diagonal, and x need not be cleared before.
void MultigridPressureSolver::gauss_seidel_colour(Level& level, int colour, bool zero_start) {
  const Stencil s = stencil_of(level);
  const int nx = level.n[0];
  double* x = level.x.data();
  const double* b = level.b.data();
  const double* inverse_diagonal = level.inverse_diagonal.data();
  for_each_row_parallel(level.n, level.threads, [&](const Row& row, int j, int k) {
    const int first = (j + k + colour) & 1;
    if (zero_start) {
      for (int i = first; i < nx; i += 2) x[row.cell + i] = b[row.cell + i] * inverse_diagonal[row.cell + i];
    } else {
      for (int i = first; i < nx; i += 2)
        x[row.cell + i] = (b[row.cell + i] + s.neighbours(row, i, x)) * inverse_diagonal[row.cell + i];
    }
  });
}

// coarse.b = the fine residual b - A x summed over each coarse cell's children, the residual computed on
// the fly. The threads share the coarse planes, each of which has its own fine planes (no write conflicts).
void MultigridPressureSolver::restrict_residual(const Level& fine, Level& coarse) {
  const Stencil s = stencil_of(fine);
  const Index3& n = coarse.n;
  for_each_row_parallel(n, fine.threads, [&](const Row& coarse_row, int j, int k) {
    double* out = coarse.b.data() + coarse_row.cell;
    std::fill(out, out + n[0], 0.0);
    for (int dk = 0; dk < children(k, fine.n[2]); ++dk)
      for (int dj = 0; dj < children(j, fine.n[1]); ++dj) {
        const Row row = row_at(fine.n, 2 * j + dj, 2 * k + dk);
        for (int i = 0; i < fine.n[0]; ++i) {
          const size_t c = row.cell + i;
          out[i / 2] += fine.b[c] - fine.x[c] * fine.diagonal[c] + s.neighbours(row, i, fine.x.data());
        }
      }
  });
}

// Dense Cholesky of the coarsest level's matrix (at most kCoarsestCells rows).
void MultigridPressureSolver::factorise_coarsest() {
  const Level& level = levels_.back();
  const Index3& n = level.n;
  const size_t m = cell_count(n);
  std::fill(coarsest_factor_.begin(), coarsest_factor_.end(), 0.0);
  double* a = coarsest_factor_.data();
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const size_t row = cell_index(n, i, j, k);
        a[row * m + row] = 1 / level.inverse_diagonal[level.padded(i, j, k)];
        const Index3 c{i, j, k};
        for (int axis = 0; axis < 3; ++axis) {
          if (c[axis] + 1 >= n[axis]) continue;
          Index3 up = c;
          ++up[axis];
          const size_t col = cell_index(n, up[0], up[1], up[2]);
          const double coupling = level.k[axis][face_index(n, axis, up[0], up[1], up[2])];
          a[row * m + col] = a[col * m + row] = -coupling;
        }
      }
  for (size_t j = 0; j < m; ++j) {
    double diagonal = a[j * m + j];
    const double unreduced = diagonal;
    for (size_t p = 0; p < j; ++p) diagonal -= a[j * m + p] * a[j * m + p];
    // A singular (all-Neumann) matrix leaves a pivot of rounding size rather than exactly zero.
    if (!(diagonal > 1e-10 * unreduced)) throw Error("pressure solver: the coarsest matrix is not positive definite (no Dirichlet face?)");
    a[j * m + j] = std::sqrt(diagonal);
    for (size_t i = j + 1; i < m; ++i) {
      double v = a[i * m + j];
      for (size_t p = 0; p < j; ++p) v -= a[i * m + p] * a[j * m + p];
      a[i * m + j] = v / a[j * m + j];
    }
  }
}

void MultigridPressureSolver::solve_coarsest() {
  Level& level = levels_.back();
  const Index3& n = level.n;
  const size_t m = cell_count(n);
  const double* l = coarsest_factor_.data();
  std::vector<double>& y = coarsest_work_;
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) y[cell_index(n, i, j, k)] = level.b[level.padded(i, j, k)];
  for (size_t i = 0; i < m; ++i) {  // L y = b
    for (size_t p = 0; p < i; ++p) y[i] -= l[i * m + p] * y[p];
    y[i] /= l[i * m + i];
  }
  for (size_t i = m; i-- > 0;) {  // L^T x = y
    for (size_t p = i + 1; p < m; ++p) y[i] -= l[p * m + i] * y[p];
    y[i] /= l[i * m + i];
  }
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) level.x[level.padded(i, j, k)] = y[cell_index(n, i, j, k)];
}

// x = M b on level l from a zero start: smoothing (red then black, sweeps times), the coarse correction, the
// mirrored smoothing (black then red): the post-smoother is the pre-smoother's adjoint, so M is symmetric.
void MultigridPressureSolver::v_cycle(size_t l) {
  if (l + 1 == levels_.size()) {
    solve_coarsest();
    return;
  }
  Level& fine = levels_[l];
  Level& coarse = levels_[l + 1];
  for (int s = 0; s < sweeps_; ++s) {
    gauss_seidel_colour(fine, 0, s == 0);
    gauss_seidel_colour(fine, 1, false);
  }
  restrict_residual(fine, coarse);
  v_cycle(l + 1);
  for_each_row_parallel(fine.n, fine.threads, [&](const Row& row, int j, int k) {
    const double* correction = coarse.x.data() + coarse.padded(0, j / 2, k / 2);
    for (int i = 0; i < fine.n[0]; ++i) fine.x[row.cell + i] += correction[i / 2];
  });
  for (int s = 0; s < sweeps_; ++s) {
    gauss_seidel_colour(fine, 1, false);
    gauss_seidel_colour(fine, 0, false);
  }
}

// z = M r: the finest level works on r and z themselves (swapped in and out; their ghosts stay zero).
void MultigridPressureSolver::precondition(std::vector<double>& r, std::vector<double>& z) {
  Level& finest = levels_.front();
  finest.b.swap(r);
  finest.x.swap(z);
  v_cycle(0);
  finest.b.swap(r);
  finest.x.swap(z);
}

namespace {

// Cell layout <-> padded layout of a level of n cells.
void to_padded(const Index3& n, const std::vector<double>& cells, std::vector<double>& padded) {
  for_each_row(n, [&](const Row& row, int j, int k) {
    std::copy_n(cells.begin() + static_cast<long>(cell_index(n, 0, j, k)), n[0], padded.begin() + static_cast<long>(row.cell));
  });
}

void from_padded(const Index3& n, const std::vector<double>& padded, std::vector<double>& cells) {
  for_each_row(n, [&](const Row& row, int j, int k) {
    std::copy_n(padded.begin() + static_cast<long>(row.cell), n[0], cells.begin() + static_cast<long>(cell_index(n, 0, j, k)));
  });
}

}  // namespace

void MultigridPressureSolver::apply(const std::vector<double>& x, std::vector<double>& y) {
  const Level& finest = levels_.front();
  const Index3& n = finest.n;
  if (x.size() != cell_count(n)) throw Error("pressure solver: apply() needs one value per cell");
  y.resize(x.size());
  to_padded(n, x, x_);
  apply_level(finest, x_, q_);
  from_padded(n, q_, y);
}

void MultigridPressureSolver::apply_preconditioner(const std::vector<double>& r, std::vector<double>& z) {
  const Index3& n = levels_.front().n;
  if (r.size() != cell_count(n)) throw Error("pressure solver: apply_preconditioner() needs one value per cell");
  z.resize(r.size());
  to_padded(n, r, r_);
  precondition(r_, z_);
  from_padded(n, z_, z);
}

// Preconditioned conjugate gradients on the padded finest level; the convergence test is Eigen's
// ConjugateGradient's (|r| <= tolerance |b| on the recursively updated residual), so the tolerance keeps
// the meaning it had with Eigen's IC-CG. Every vector operation runs over the planes in parallel, the dot
// products fused into the passes that produce their operands; sums are added plane by plane in order, so
// the iterates do not depend on the thread count.
void MultigridPressureSolver::set_active_threads(int threads) {
  for (Level& level : levels_) level.threads = cell_count(level.n) >= kMinCellsForThreads ? threads : 1;
}

PressureSolveResult MultigridPressureSolver::solve(const std::vector<double>& b, std::vector<double>& p,
                                                   double tolerance, int max_iterations) {
  set_active_threads(choice_.begin());
  const PressureSolveResult result = solve_cg(b, p, tolerance, max_iterations);
  choice_.done();
  return result;
}

PressureSolveResult MultigridPressureSolver::solve_cg(const std::vector<double>& b, std::vector<double>& p,
                                                      double tolerance, int max_iterations) {
  const Level& finest = levels_.front();
  const Index3& n = finest.n;
  if (b.size() != cell_count(n) || p.size() != cell_count(n))
    throw Error("pressure solver: solve() needs one value per cell");
  const int threads = finest.threads, nx = n[0];
  const Stencil s = stencil_of(finest);
  const double* diagonal = finest.diagonal.data();
  double *x = x_.data(), *r = r_.data(), *z = z_.data(), *q = q_.data(), *d = direction_.data();
  PressureSolveResult result;
  // r = b - A p, and |b|^2, |r|^2.
  double b_norm2 = 0, r_norm2 = 0;
  to_padded(n, p, x_);
  to_padded(n, b, r_);
  b_norm2 = sum_rows(n, threads, plane_sums_, [&](const Row& row) {
    double sum = 0;
    for (int i = 0; i < nx; ++i) sum += r[row.cell + i] * r[row.cell + i];
    return sum;
  });
  if (b_norm2 == 0) {
    std::fill(p.begin(), p.end(), 0.0);
    result.converged = true;
    return result;
  }
  const double threshold2 = tolerance * tolerance * b_norm2;
  r_norm2 = sum_rows(n, threads, plane_sums_, [&](const Row& row) {
    double sum = 0;
    for (int i = 0; i < nx; ++i) {
      const size_t c = row.cell + i;
      r[c] -= x[c] * diagonal[c] - s.neighbours(row, i, x);
      sum += r[c] * r[c];
    }
    return sum;
  });
  auto dot_r_z = [&] {
    return sum_rows(n, threads, plane_sums_, [&](const Row& row) {
      double sum = 0;
      for (int i = 0; i < nx; ++i) sum += r[row.cell + i] * z[row.cell + i];
      return sum;
    });
  };
  int iteration = 0;
  if (r_norm2 > threshold2) {
    precondition(r_, z_);
    r = r_.data();
    z = z_.data();
    for_each_row_parallel(n, threads, [&](const Row& row, int, int) { std::copy_n(z + row.cell, nx, d + row.cell); });
    double rz = dot_r_z();
    while (iteration < max_iterations) {
      // q = A d and d.q in one pass.
      const double dq = sum_rows(n, threads, plane_sums_, [&](const Row& row) {
        double sum = 0;
        for (int i = 0; i < nx; ++i) {
          const size_t c = row.cell + i;
          q[c] = d[c] * diagonal[c] - s.neighbours(row, i, d);
          sum += d[c] * q[c];
        }
        return sum;
      });
      const double alpha = rz / dq;
      r_norm2 = sum_rows(n, threads, plane_sums_, [&](const Row& row) {
        double sum = 0;
        for (int i = 0; i < nx; ++i) {
          const size_t c = row.cell + i;
          x[c] += alpha * d[c];
          r[c] -= alpha * q[c];
          sum += r[c] * r[c];
        }
        return sum;
      });
      ++iteration;
      if (!(r_norm2 > threshold2)) break;  // also stops on NaN
      precondition(r_, z_);
      r = r_.data();
      z = z_.data();
      const double rz_next = dot_r_z();
      const double beta = rz_next / rz;
      rz = rz_next;
      for_each_row_parallel(n, threads, [&](const Row& row, int, int) {
        for (int i = 0; i < nx; ++i) d[row.cell + i] = z[row.cell + i] + beta * d[row.cell + i];
      });
    }
  }
  result.iterations = iteration;
  result.relative_residual = std::sqrt(r_norm2 / b_norm2);
  result.converged = r_norm2 <= threshold2;
  from_padded(n, x_, p);
  return result;
}

}  // namespace cor::cfd

#include "cor/cfd/pressure.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

namespace {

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

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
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
  level.inverse_diagonal.assign(level.padded_size(), 0.0);
  level.x.assign(level.padded_size(), 0.0);
  level.b.assign(level.padded_size(), 0.0);
  level.r.assign(level.padded_size(), 0.0);
  level.stride_y = static_cast<size_t>(n[0]) + 2;
  level.stride_z = level.stride_y * (static_cast<size_t>(n[1]) + 2);
  return level;
}

MultigridPressureSolver::MultigridPressureSolver(const Index3& cells, int smoothing_sweeps) : sweeps_(smoothing_sweeps) {
  for (int a = 0; a < 3; ++a)
    if (cells[a] < 1) throw Error("pressure solver: cell counts must be >= 1");
  if (sweeps_ < 1) throw Error("pressure solver: smoothing_sweeps must be >= 1");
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
  for_each_row(level.n, [&](const Row& row, int, int) {
    for (int i = 0; i < level.n[0]; ++i)
      y[row.cell + i] = x[row.cell + i] / level.inverse_diagonal[row.cell + i] - s.neighbours(row, i, x.data());
  });
}

void MultigridPressureSolver::residual(Level& level) {
  const Stencil s = stencil_of(level);
  for_each_row(level.n, [&](const Row& row, int, int) {
    for (int i = 0; i < level.n[0]; ++i) {
      const size_t c = row.cell + i;
      level.r[c] = level.b[c] - level.x[c] / level.inverse_diagonal[c] + s.neighbours(row, i, level.x.data());
    }
  });
}

namespace {

// One Gauss-Seidel update of cell i of a row.
template <class Level>
void relax(Level& level, const Stencil& s, const Row& row, int i) {
  const size_t c = row.cell + i;
  level.x[c] = (level.b[c] + s.neighbours(row, i, level.x.data())) * level.inverse_diagonal[c];
}

}  // namespace

// Lexicographic Gauss-Seidel (x fastest, then y, then z), two rows at a time: cell i - 1 of row j + 1 is
// updated right after cell i of row j, which is all it needs from row j, so the result is the plain
// sweep's while the two rows' recurrences through x[c - 1] interleave (one alone is latency-bound).
void MultigridPressureSolver::gauss_seidel_forward(Level& level) {
  const Stencil s = stencil_of(level);
  const Index3& n = level.n;
  for (int k = 0; k < n[2]; ++k) {
    int j = 0;
    for (; j + 1 < n[1]; j += 2) {
      const Row lower = row_at(n, j, k), upper = row_at(n, j + 1, k);
      relax(level, s, lower, 0);
      for (int i = 1; i < n[0]; ++i) {
        relax(level, s, lower, i);
        relax(level, s, upper, i - 1);
      }
      relax(level, s, upper, n[0] - 1);
    }
    if (j < n[1]) {
      const Row last = row_at(n, j, k);
      for (int i = 0; i < n[0]; ++i) relax(level, s, last, i);
    }
  }
}

// The forward sweep's adjoint: the same updates in reverse order (so that the V-cycle is symmetric).
void MultigridPressureSolver::gauss_seidel_backward(Level& level) {
  const Stencil s = stencil_of(level);
  const Index3& n = level.n;
  for (int k = n[2]; k-- > 0;) {
    int j = n[1] - 1;
    for (; j >= 1; j -= 2) {
      const Row upper = row_at(n, j, k), lower = row_at(n, j - 1, k);
      relax(level, s, upper, n[0] - 1);
      for (int i = n[0] - 2; i >= 0; --i) {
        relax(level, s, upper, i);
        relax(level, s, lower, i + 1);
      }
      relax(level, s, lower, 0);
    }
    if (j >= 0) {
      const Row last = row_at(n, j, k);
      for (int i = n[0]; i-- > 0;) relax(level, s, last, i);
    }
  }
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

// x = M b on level l from a zero start: smoothing, the coarse correction, the mirrored smoothing.
void MultigridPressureSolver::v_cycle(size_t l) {
  if (l + 1 == levels_.size()) {
    solve_coarsest();
    return;
  }
  Level& fine = levels_[l];
  Level& coarse = levels_[l + 1];
  std::fill(fine.x.begin(), fine.x.end(), 0.0);
  for (int s = 0; s < sweeps_; ++s) {
    gauss_seidel_forward(fine);
  }
  residual(fine);
  std::fill(coarse.b.begin(), coarse.b.end(), 0.0);
  for_each_row(fine.n, [&](const Row& row, int j, int k) {
    for (int i = 0; i < fine.n[0]; ++i) coarse.b[coarse.padded(i / 2, j / 2, k / 2)] += fine.r[row.cell + i];
  });
  v_cycle(l + 1);
  for_each_row(fine.n, [&](const Row& row, int j, int k) {
    for (int i = 0; i < fine.n[0]; ++i) fine.x[row.cell + i] += coarse.x[coarse.padded(i / 2, j / 2, k / 2)];
  });
  for (int s = 0; s < sweeps_; ++s) {
    gauss_seidel_backward(fine);
  }
}

void MultigridPressureSolver::precondition(const std::vector<double>& r, std::vector<double>& z) {
  Level& finest = levels_.front();
  std::copy(r.begin(), r.end(), finest.b.begin());
  v_cycle(0);
  std::copy(finest.x.begin(), finest.x.end(), z.begin());
}

void MultigridPressureSolver::apply(const std::vector<double>& x, std::vector<double>& y) {
  const Level& finest = levels_.front();
  const Index3& n = finest.n;
  if (x.size() != cell_count(n)) throw Error("pressure solver: apply() needs one value per cell");
  y.resize(x.size());
  for_each_row(n, [&](const Row& row, int j, int k) {
    std::copy_n(x.begin() + static_cast<long>(cell_index(n, 0, j, k)), n[0], x_.begin() + static_cast<long>(row.cell));
  });
  apply_level(finest, x_, q_);
  for_each_row(n, [&](const Row& row, int j, int k) {
    std::copy_n(q_.begin() + static_cast<long>(row.cell), n[0], y.begin() + static_cast<long>(cell_index(n, 0, j, k)));
  });
}

// Preconditioned conjugate gradients on the padded finest level; the convergence test is Eigen's
// ConjugateGradient's (|r| <= tolerance |b| on the recursively updated residual), so the tolerance keeps
// the meaning it had with Eigen's IC-CG.
PressureSolveResult MultigridPressureSolver::solve(const std::vector<double>& b, std::vector<double>& p,
                                                   double tolerance, int max_iterations) {
  const Level& finest = levels_.front();
  const Index3& n = finest.n;
  if (b.size() != cell_count(n) || p.size() != cell_count(n))
    throw Error("pressure solver: solve() needs one value per cell");
  PressureSolveResult result;
  std::fill(z_.begin(), z_.end(), 0.0);
  for_each_row(n, [&](const Row& row, int j, int k) {
    const size_t first = cell_index(n, 0, j, k);
    std::copy_n(p.begin() + static_cast<long>(first), n[0], x_.begin() + static_cast<long>(row.cell));
    std::copy_n(b.begin() + static_cast<long>(first), n[0], z_.begin() + static_cast<long>(row.cell));
  });
  const double b_norm2 = dot(z_, z_);
  if (b_norm2 == 0) {
    std::fill(p.begin(), p.end(), 0.0);
    result.converged = true;
    return result;
  }
  const double threshold2 = tolerance * tolerance * b_norm2;
  apply_level(finest, x_, q_);
  for (size_t i = 0; i < r_.size(); ++i) r_[i] = z_[i] - q_[i];
  double r_norm2 = dot(r_, r_);
  int iteration = 0;
  if (r_norm2 > threshold2) {
    precondition(r_, z_);
    direction_ = z_;
    double rz = dot(r_, z_);
    while (iteration < max_iterations) {
      apply_level(finest, direction_, q_);
      const double alpha = rz / dot(direction_, q_);
      for (size_t i = 0; i < x_.size(); ++i) {
        x_[i] += alpha * direction_[i];
        r_[i] -= alpha * q_[i];
      }
      ++iteration;
      r_norm2 = dot(r_, r_);
      if (!(r_norm2 > threshold2)) break;  // also stops on NaN
      precondition(r_, z_);
      const double rz_next = dot(r_, z_);
      const double beta = rz_next / rz;
      rz = rz_next;
      for (size_t i = 0; i < direction_.size(); ++i) direction_[i] = z_[i] + beta * direction_[i];
    }
  }
  result.iterations = iteration;
  result.relative_residual = std::sqrt(r_norm2 / b_norm2);
  result.converged = r_norm2 <= threshold2;
  for_each_row(n, [&](const Row& row, int j, int k) {
    std::copy_n(x_.begin() + static_cast<long>(row.cell), n[0], p.begin() + static_cast<long>(cell_index(n, 0, j, k)));
  });
  return result;
}

}  // namespace cor::cfd

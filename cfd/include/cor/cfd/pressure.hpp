#pragma once
// Matrix-free solver for the projection's pressure equation: a cell-centred, variable-coefficient Poisson
// problem on a box of cells,
//
//   (A p)_c = sum over the six faces f of cell c of k_f (p_c - p_f),
//
// where p_f is the neighbour across f, or 0 across a boundary face. So k_f = 0 on a boundary face is a
// Neumann face (wall, velocity inlet) and k_f > 0 a Dirichlet face whose value the caller has moved into
// the right-hand side (the outlet: k_f p_out). A is symmetric, and positive definite with one Dirichlet face.
//
// Conjugate gradients preconditioned by one geometric multigrid V-cycle: cells are merged in pairs per axis
// (an odd count leaves a last cell of one; an axis of one cell stays), restriction sums the residuals of a
// coarse cell's children, prolongation copies the coarse correction to them (so the V-cycle is symmetric,
// as CG needs), and the coarse face coefficient is the sum of the fine ones it covers times the ratio of the
// cell widths across it (the rediscretisation of the same conductance); red-black Gauss-Seidel smoothing
// (red then black before the coarse correction, black then red after it) and a dense Cholesky solve on the
// coarsest level (<= kCoarsestCells cells). All buffers are sized once by the constructor.
#include <array>
#include <vector>

#include "cor/cfd/grid.hpp"

namespace cor::cfd {

struct PressureSolveResult {
  int iterations = 0;
  double relative_residual = 0;  // |b - A p| / |b| (recursive CG residual), 0 for b = 0
  bool converged = false;
};

class MultigridPressureSolver {
 public:
  static constexpr int kCoarsestCells = 32;

  // cells: the grid's cell counts (each >= 1).
  explicit MultigridPressureSolver(const Index3& cells, int smoothing_sweeps = 2);

  // The finest level's face coefficients in the Grid's face layout (component a: the faces normal to a,
  // cells[a] + 1 along a). Fill them, then call update() before solve().
  std::array<std::vector<double>, 3>& face_coefficients() { return levels_.front().k; }
  const std::array<std::vector<double>, 3>& face_coefficients() const { return levels_.front().k; }
  // Rebuilds the diagonals, the coarse levels and the coarsest factorisation from face_coefficients().
  // Throws cor::Error when a cell has no coupling at all or the coarsest matrix is not positive definite
  // (no Dirichlet face).
  void update();

  // Solves A p = b to |b - A p| <= tolerance |b|, starting from p (warm start); b and p in the Grid's cell
  // layout. Never throws on non-convergence: the caller names the step.
  PressureSolveResult solve(const std::vector<double>& b, std::vector<double>& p, double tolerance,
                            int max_iterations);

  // y = A x (cell layout), for tests.
  void apply(const std::vector<double>& x, std::vector<double>& y);
  int level_count() const { return static_cast<int>(levels_.size()); }

 private:
  // One grid level. Cell vectors are padded with one ghost layer per side (kept at zero), so that the
  // stencil needs no bounds checks: the ghost of a boundary face is the 0 of the definition above.
  struct Level {
    Index3 n{};
    std::array<std::vector<double>, 3> k;  // face coefficients, face layout
    std::vector<double> inverse_diagonal;  // padded
    std::vector<double> x, b, r;           // padded: correction, right-hand side, residual
    size_t stride_y = 0, stride_z = 0;     // padded strides
    size_t padded(int i, int j, int k) const { return (static_cast<size_t>(k + 1) * (n[1] + 2) + (j + 1)) * (n[0] + 2) + (i + 1); }
    size_t padded_size() const { return static_cast<size_t>(n[0] + 2) * (n[1] + 2) * (n[2] + 2); }
  };

  static Level make_level(const Index3& n);
  static void build_coarse_coefficients(const Level& fine, Level& coarse);
  static void compute_inverse_diagonal(Level& level);
  static void apply_level(const Level& level, const std::vector<double>& x, std::vector<double>& y);
  static void residual(Level& level);            // r = b - A x
  static void gauss_seidel_forward(Level& level);   // cells in increasing index order
  static void gauss_seidel_backward(Level& level);  // the reverse order: the forward sweep's adjoint
  void factorise_coarsest();
  void solve_coarsest();
  void v_cycle(size_t level);
  void precondition(const std::vector<double>& r, std::vector<double>& z);  // z = M r, padded

  int sweeps_;
  std::vector<Level> levels_;
  std::vector<double> coarsest_factor_;  // dense lower Cholesky factor, row-major
  std::vector<double> coarsest_work_;
  std::vector<double> r_, z_, q_, direction_, x_;  // CG vectors, padded like the finest level
};

}  // namespace cor::cfd

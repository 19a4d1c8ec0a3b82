// The multigrid-preconditioned CG pressure solver against independent expectations: the operator against an
// Eigen sparse matrix assembled from the same face coefficients, the solution against Eigen's IC-CG (the
// solver it replaced) and against a manufactured field, an exact discrete solution of a layered column, and
// the iteration count that only a working preconditioner reaches.
#include <gtest/gtest.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <cmath>
#include <cstdio>
#include <random>

#include "cor/cfd/pressure.hpp"
#include "cor/common/error.hpp"

namespace {

using namespace cor::cfd;

size_t face_index(const Index3& n, int axis, const Index3& f) {
  Index3 d = n;
  ++d[axis];
  return (static_cast<size_t>(f[2]) * d[1] + f[1]) * d[0] + f[0];
}

size_t cell_index(const Index3& n, const Index3& c) { return (static_cast<size_t>(c[2]) * n[1] + c[1]) * n[0] + c[0]; }

size_t cells(const Index3& n) { return static_cast<size_t>(n[0]) * n[1] * n[2]; }

// fn(f) for every face f normal to `axis` (n[axis] + 1 along it).
template <class Fn>
void for_each_face(const Index3& n, int axis, Fn&& fn) {
  Index3 d = n;
  ++d[axis];
  for (int z = 0; z < d[2]; ++z)
    for (int y = 0; y < d[1]; ++y)
      for (int x = 0; x < d[0]; ++x) fn(Index3{x, y, z});
}

// Coefficients like the projection's, k = A eps^2 d / h: eps in [0.4, 1] at random per cell (a packed bed's
// contrast, 6x in eps^2), face values the mean of their cells; Neumann on every side and the bottom,
// Dirichlet on the top (half a cell: twice the interior coefficient).
void fill_bed_like(MultigridPressureSolver& solver, const Index3& n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> eps_of(0.4, 1.0);
  std::vector<double> eps(cells(n));
  for (double& e : eps) e = eps_of(rng);
  auto& k = solver.face_coefficients();
  for (int a = 0; a < 3; ++a) {
    std::fill(k[a].begin(), k[a].end(), 0.0);
    for_each_face(n, a, [&](const Index3& f) {
      if (f[a] == 0 || (f[a] == n[a] && a != 2)) return;  // Neumann
      Index3 below = f;
      --below[a];
      const bool top = f[a] == n[a];
      const double e = top ? eps[cell_index(n, below)] : 0.5 * (eps[cell_index(n, below)] + eps[cell_index(n, f)]);
      k[a][face_index(n, a, f)] = e * e * (top ? 2.0 : 1.0);
    });
  }
  solver.update();
}

// The same operator as an Eigen matrix, assembled face by face (independent of the solver's stencil code).
Eigen::SparseMatrix<double> eigen_matrix(const MultigridPressureSolver& solver, const Index3& n) {
  std::vector<Eigen::Triplet<double>> entries;
  std::vector<double> diagonal(cells(n), 0.0);
  const auto& k = solver.face_coefficients();
  for (int a = 0; a < 3; ++a)
    for_each_face(n, a, [&](const Index3& f) {
      const double c = k[a][face_index(n, a, f)];
      Index3 below = f;
      --below[a];
      const bool has_below = f[a] > 0, has_above = f[a] < n[a];
      if (has_below) diagonal[cell_index(n, below)] += c;
      if (has_above) diagonal[cell_index(n, f)] += c;
      if (has_below && has_above) {
        entries.emplace_back(cell_index(n, below), cell_index(n, f), -c);
        entries.emplace_back(cell_index(n, f), cell_index(n, below), -c);
      }
    });
  for (size_t i = 0; i < diagonal.size(); ++i) entries.emplace_back(i, i, diagonal[i]);
  Eigen::SparseMatrix<double> m(static_cast<long>(cells(n)), static_cast<long>(cells(n)));
  m.setFromTriplets(entries.begin(), entries.end());
  return m;
}

std::vector<double> random_field(size_t count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<double> v(count);
  for (double& x : v) x = value(rng);
  return v;
}

double max_abs_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
  return worst;
}

// Odd counts on every axis (coarse cells of one child at each level's end) and an axis of one cell.
class PressureGrid : public ::testing::TestWithParam<Index3> {};

TEST_P(PressureGrid, OperatorIsTheAssembledMatrix) {
  const Index3 n = GetParam();
  MultigridPressureSolver solver(n);
  fill_bed_like(solver, n, 7);
  const std::vector<double> x = random_field(cells(n), 3);
  std::vector<double> y;
  solver.apply(x, y);
  const Eigen::VectorXd expected = eigen_matrix(solver, n) * Eigen::Map<const Eigen::VectorXd>(x.data(), x.size());
  double worst = 0;
  for (size_t i = 0; i < y.size(); ++i) worst = std::max(worst, std::abs(y[i] - expected[static_cast<long>(i)]));
  EXPECT_LT(worst, 1e-14 * 8) << "rounding of six products of O(1) terms";
}

// A manufactured field: b = A p_exact (Eigen's product), then solve from zero. The error is bounded by
// cond(A) times the relative residual; cond(A) ~ (largest extent)^2 x eps^2 contrast ~ 41^2 x 6 = 1e4 here,
// so a 1e-12 residual leaves < 1e-8 of |p|; Eigen's IC-CG to the same tolerance lands on the same field.
TEST_P(PressureGrid, SolvesAManufacturedFieldLikeEigenIncompleteCholesky) {
  const Index3 n = GetParam();
  MultigridPressureSolver solver(n);
  fill_bed_like(solver, n, 11);
  const Eigen::SparseMatrix<double> m = eigen_matrix(solver, n);
  const std::vector<double> exact = random_field(cells(n), 5);
  const Eigen::VectorXd b_eigen = m * Eigen::Map<const Eigen::VectorXd>(exact.data(), exact.size());
  const std::vector<double> b(b_eigen.data(), b_eigen.data() + b_eigen.size());
  std::vector<double> p(cells(n), 0.0);
  const PressureSolveResult r = solver.solve(b, p, 1e-12, 500);
  ASSERT_TRUE(r.converged) << "residual " << r.relative_residual << " after " << r.iterations;
  EXPECT_LE(r.relative_residual, 1e-12);
  EXPECT_LT(max_abs_difference(p, exact), 1e-8);

  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                           Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::NaturalOrdering<int>>>
      cg;
  cg.setTolerance(1e-12);
  cg.compute(m);
  const Eigen::VectorXd reference = cg.solve(b_eigen);
  ASSERT_EQ(cg.info(), Eigen::Success);
  const std::vector<double> ic(reference.data(), reference.data() + reference.size());
  EXPECT_LT(max_abs_difference(p, ic), 1e-8);
  std::printf("%d x %d x %d: %d levels, %d MG-CG iterations vs %ld IC-CG to 1e-12; error %.1e\n", n[0], n[1], n[2],
              solver.level_count(), r.iterations, static_cast<long>(cg.iterations()), max_abs_difference(p, exact));
}

INSTANTIATE_TEST_SUITE_P(OddSizes, PressureGrid,
                         ::testing::Values(Index3{7, 5, 13}, Index3{13, 7, 41}, Index3{1, 1, 9}, Index3{9, 1, 40},
                                           Index3{26, 14, 20}));

// A layered column with Neumann sides and bottom and the Dirichlet top: a source q in every bottom cell
// must leave through the top, so each z face of a column carries q and p_k - p_{k+1} = q / k_{k+1} exactly
// (p = 0 beyond the top face). The coefficient changes by 10x between layers.
TEST(Pressure, LayeredColumnHasItsExactDiscreteSolution) {
  const Index3 n{5, 3, 11};
  MultigridPressureSolver solver(n);
  auto& k = solver.face_coefficients();
  for (auto& c : k) std::fill(c.begin(), c.end(), 0.0);
  auto layer_coefficient = [](int face) { return face % 2 == 0 ? 0.3 : 3.0; };
  for (int z = 1; z <= n[2]; ++z)
    for (int y = 0; y < n[1]; ++y)
      for (int x = 0; x < n[0]; ++x) k[2][face_index(n, 2, {x, y, z})] = layer_coefficient(z);
  for (int a = 0; a < 2; ++a)  // lateral faces inside: they carry nothing in the exact solution
    for_each_face(n, a, [&](const Index3& f) {
      if (f[a] > 0 && f[a] < n[a]) k[a][face_index(n, a, f)] = 1.7;
    });
  solver.update();
  const double q = 2.5;
  std::vector<double> b(cells(n), 0.0), p(cells(n), 0.0);
  for (int y = 0; y < n[1]; ++y)
    for (int x = 0; x < n[0]; ++x) b[cell_index(n, {x, y, 0})] = q;
  const PressureSolveResult r = solver.solve(b, p, 1e-12, 200);
  ASSERT_TRUE(r.converged);
  std::vector<double> exact(n[2]);
  double above = 0;
  for (int z = n[2] - 1; z >= 0; --z) exact[z] = above += q / layer_coefficient(z + 1);
  for (int z = 0; z < n[2]; ++z)
    for (int y = 0; y < n[1]; ++y)
      for (int x = 0; x < n[0]; ++x)
        EXPECT_NEAR(p[cell_index(n, {x, y, z})], exact[z], 1e-9 * exact[0]) << "cell " << x << " " << y << " " << z;
}

// The full spouted-bed grid from zero: a working V-cycle preconditioner needs few iterations for 1e-10
// (IC-CG needed ~150 on this grid). If the coarse correction or the smoother were broken, the bound fails.
TEST(Pressure, FullBedGridConvergesInFewIterations) {
  const Index3 n{26, 14, 167};
  MultigridPressureSolver solver(n);
  fill_bed_like(solver, n, 13);
  const std::vector<double> b = random_field(cells(n), 17);
  std::vector<double> p(cells(n), 0.0);
  const PressureSolveResult r = solver.solve(b, p, 1e-10, 1000);
  std::printf("26 x 14 x 167: %d levels, %d iterations to %.1e\n", solver.level_count(), r.iterations,
              r.relative_residual);
  ASSERT_TRUE(r.converged);
  EXPECT_LE(r.iterations, 25);
  // A warm start from the solution converges at once.
  const PressureSolveResult again = solver.solve(b, p, 1e-10, 1000);
  EXPECT_LE(again.iterations, 1);
}

// The red-black smoother's colours are independent and the dot products are added plane by plane, so the
// iterates do not depend on the thread count: the same bits on 1, 2 and 3 threads (this grid threads its
// two finest levels, 36,400 and 4,550 cells).
TEST(Pressure, ThreadsGiveTheSameBits) {
  const Index3 n{26, 14, 100};
  const std::vector<double> b = random_field(cells(n), 19);
  std::vector<double> serial;
  int serial_iterations = 0;
  for (int threads : {1, 2, 3}) {
    MultigridPressureSolver solver(n, 2, threads);
    EXPECT_EQ(solver.threads(), threads);
    fill_bed_like(solver, n, 23);
    std::vector<double> p(cells(n), 0.0);
    const PressureSolveResult r = solver.solve(b, p, 1e-10, 1000);
    ASSERT_TRUE(r.converged) << threads;
    if (threads == 1) {
      serial = p;
      serial_iterations = r.iterations;
    } else {
      EXPECT_EQ(r.iterations, serial_iterations) << threads;
      EXPECT_EQ(p, serial) << threads;
    }
  }
}

// CG needs a symmetric positive definite preconditioner: the V-cycle (red then black before the coarse
// correction, black then red after) must satisfy r2.M r1 = r1.M r2 and r.M r > 0, on odd sizes and threads.
TEST(Pressure, VCycleIsSymmetricPositiveDefinite) {
  for (const Index3& n : {Index3{13, 7, 41}, Index3{26, 14, 40}}) {
    MultigridPressureSolver solver(n, 2, 2);
    fill_bed_like(solver, n, 29);
    const std::vector<double> r1 = random_field(cells(n), 31), r2 = random_field(cells(n), 37);
    std::vector<double> z1, z2;
    solver.apply_preconditioner(r1, z1);
    solver.apply_preconditioner(r2, z2);
    double r2z1 = 0, r1z2 = 0, r1z1 = 0, norm = 0;
    for (size_t i = 0; i < r1.size(); ++i) {
      r2z1 += r2[i] * z1[i];
      r1z2 += r1[i] * z2[i];
      r1z1 += r1[i] * z1[i];
      norm += z1[i] * z1[i];
    }
    norm = std::sqrt(norm * static_cast<double>(r1.size()));
    EXPECT_NEAR(r2z1, r1z2, 1e-13 * norm) << n[0] << " x " << n[1] << " x " << n[2];
    EXPECT_GT(r1z1, 0);
  }
}

// A spouted bed's coefficients: k = eps^2 / a with a = eps rho/dt + beta, so the packed bed's faces
// (beta ~ 1e5-1e6) conduct ~1000x less than the freeboard's, except a spout column through it; the
// noise is +-30% per face. CG with the red-black V-cycle still converges fast, and to the true residual.
TEST(Pressure, SpoutedBedContrastConvergesToTheTrueResidual) {
  const Index3 n{26, 14, 167};
  MultigridPressureSolver solver(n, 2, 2);
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> noise(0.7, 1.3);
  auto& k = solver.face_coefficients();
  for (int a = 0; a < 3; ++a) {
    std::fill(k[a].begin(), k[a].end(), 0.0);
    for_each_face(n, a, [&](const Index3& f) {
      if (f[a] == 0 || (f[a] == n[a] && a != 2)) return;
      const bool spout = f[0] >= 11 && f[0] <= 14 && f[1] >= 5 && f[1] <= 8;
      const double base = f[2] < 32 && !spout ? 1e-3 : 1.0;
      k[a][face_index(n, a, f)] = base * noise(rng) * (f[a] == n[a] ? 2.0 : 1.0);
    });
  }
  solver.update();
  const std::vector<double> b = random_field(cells(n), 43);
  std::vector<double> p(cells(n), 0.0), ap;
  const PressureSolveResult r = solver.solve(b, p, 1e-10, 1000);
  std::printf("spouted-bed contrast: %d iterations to %.1e\n", r.iterations, r.relative_residual);
  ASSERT_TRUE(r.converged);
  EXPECT_LE(r.iterations, 30);
  solver.apply(p, ap);
  double residual = 0, b_norm = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    residual += (b[i] - ap[i]) * (b[i] - ap[i]);
    b_norm += b[i] * b[i];
  }
  EXPECT_LT(std::sqrt(residual / b_norm), 1e-9);
}

TEST(Pressure, ZeroRightHandSideAndMissingDirichletFace) {
  const Index3 n{3, 2, 4};
  MultigridPressureSolver solver(n);
  fill_bed_like(solver, n, 1);
  std::vector<double> b(cells(n), 0.0), p(cells(n), 1.0);
  const PressureSolveResult r = solver.solve(b, p, 1e-10, 10);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(max_abs_difference(p, b), 0.0);
  // Neumann everywhere: singular, refused by the coarsest factorisation.
  auto& k = solver.face_coefficients();
  for (int y = 0; y < n[1]; ++y)
    for (int x = 0; x < n[0]; ++x) k[2][face_index(n, 2, {x, y, n[2]})] = 0;
  EXPECT_THROW(solver.update(), cor::Error);
}

}  // namespace

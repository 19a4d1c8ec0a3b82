// Particles and gas together: the kernel conserves particle volume, a single particle in an up-flow
// reaches its drag law's terminal slip, a fixed packed bed's pressure drop is the drag law's (Ergun for
// Gidaspow) and equals the fluid force summed over its particles.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "cor/cfd/coupling.hpp"
#include "cor/common/error.hpp"

namespace {

using namespace cor::cfd;

constexpr double kGravity = 9.81;

TEST(Coupling, KernelConservesParticleVolumeNearWallsToo) {
  const Grid grid({{6, 5, 8}, {0, 0, 0}, {0.03, 0.025, 0.04}});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(0, 0.03), uy(0, 0.025), uz(0, 0.04), ur(0.5e-3, 2e-3);
  std::vector<Vec3> x, v;
  std::vector<double> r;
  double volume = 0;
  for (int p = 0; p < 200; ++p) {
    x.push_back({ux(rng), uy(rng), uz(rng)});
    v.push_back({});
    r.push_back(ur(rng));
    volume += sphere_volume(r.back());
  }
  x[0] = {0, 0, 0};  // a corner: only one eighth of the kernel lies inside
  const BvkDrag drag;
  Coupling coupling(grid, drag);
  coupling.deposit({x, v, r});
  double on_grid = 0;
  for (double eps : coupling.void_fraction()) on_grid += (1 - eps) * grid.cell_volume();
  EXPECT_NEAR(on_grid, volume, 1e-12 * volume);
  EXPECT_EQ(coupling.clipped_solids_volume(), 0);
  x[5] = {0.031, 0.01, 0.01};
  EXPECT_THROW(coupling.deposit({x, v, r}), cor::Error);
}

// The slip at which drag plus buoyancy carries the particle's weight, K(eps, w) V w = (rho_p - rho_g) V g,
// by bisection (K w grows monotonically with w for every law).
double terminal_slip(const DragModel& drag, double eps, double d, double rho_p, double rho_g, double mu) {
  double lo = 0, hi = 100;
  for (int it = 0; it < 200; ++it) {
    const double w = 0.5 * (lo + hi);
    const double balance = drag.coefficient({eps, w, d, rho_g, mu}) * w - (rho_p - rho_g) * kGravity;
    (balance > 0 ? hi : lo) = w;
  }
  return 0.5 * (lo + hi);
}

// A 0.5 mm glass bead in a uniform air up-flow, explicit Euler with the coupled gas (two-way). The
// analytic slip is solved at the void fraction the bead sees (its own volume over the kernel,
// 1 - eps ~ 1e-4, which BVK's sqrt(phi) term turns into ~1.5% of drag). After 3 s (~8 response times
// v_t/g) the transient is below e^-8 = 3e-4; the bead's own wake in 1 cm cells perturbs the gas it sees by
// less than 1e-4: 0.2% tolerance (measured: 2e-5 BVK, 9e-6 Wen-Yu).
class TerminalVelocity : public testing::TestWithParam<const char*> {};

TEST_P(TerminalVelocity, SingleParticleReachesTheDragLawsTerminalSlip) {
  const auto drag = make_drag_model(GetParam());
  const GasProperties gas;
  const double d = 0.5e-3, rho_p = 2526, mass = rho_p * sphere_volume(d / 2);
  const double expected_dilute = terminal_slip(*drag, 1.0, d, rho_p, gas.density_kg_m3(), gas.viscosity_Pa_s);
  const Grid grid({{4, 4, 8}, {0, 0, 0}, {0.04, 0.04, 0.08}});
  Boundaries bc;
  bc.background_velocity_m_s = expected_dilute + 0.3;  // the bead drifts up at ~0.3 m/s
  bc.x_walls = bc.y_walls = SideWall::free_slip;       // keeps the undisturbed flow uniform
  GasSolver solver(grid, gas, bc);
  Coupling coupling(grid, *drag);
  MomentumExchange exchange(grid);
  std::vector<Vec3> x{{0.02, 0.02, 0.03}}, v{{0, 0, 0}};
  const std::vector<double> r{d / 2};
  coupling.deposit({x, v, r});
  solver.initialise_void_fraction(coupling.void_fraction());
  const double dt = 1e-3;
  ParticleForces f;
  for (int s = 0; s < 3000; ++s) {
    coupling.deposit({x, v, r});
    f = coupling.forces({x, v, r}, solver, exchange);
    for (int a = 0; a < 3; ++a) v[0][a] += dt * (f.drag[0][a] + f.pressure_gradient[0][a]) / mass;
    v[0].z -= dt * kGravity;
    for (int a = 0; a < 3; ++a) x[0][a] += dt * v[0][a];
    if (x[0].z > 0.05) x[0].z -= 0.02;  // the flow is uniform: recycle the bead into the middle
    coupling.deposit({x, v, r});
    solver.set_void_fraction(coupling.void_fraction());
    solver.step(dt, &exchange);
  }
  const double eps_seen = f.void_fraction[0];
  const double expected = terminal_slip(*drag, eps_seen, d, rho_p, gas.density_kg_m3(), gas.viscosity_Pa_s);
  const Vec3 u = solver.cell_velocity({1, 1, static_cast<int>(x[0].z / 0.01)});
  const double slip = u.z - v[0].z;
  EXPECT_NEAR(slip / expected, 1.0, 2e-3) << GetParam() << ": terminal slip " << expected << " m/s (dilute "
                                          << expected_dilute << "), eps " << eps_seen << ", Re " << f.reynolds[0];
  RecordProperty("slip_error", std::to_string(slip / expected - 1));
  std::printf("%s: slip %.5f m/s, analytic %.5f m/s, rel. error %.2e, Re %.1f\n", GetParam(), slip, expected,
              slip / expected - 1, f.reynolds[0]);
}

INSTANTIATE_TEST_SUITE_P(Laws, TerminalVelocity, testing::Values("bvk", "wen-yu", "gidaspow"));

// A fixed bed of spheres on a simple cubic lattice (spacing s = h/2, d such that eps = 0.5) between
// z = 10 and 50 mm of a 2 mm grid: with the hat kernel of half-width h the lattice deposits exactly
// eps = 0.5 in every cell whose kernel lies inside the bed. Side walls are free-slip (no wall friction,
// which Ergun excludes). Steady state of Model A in the uniform interior:
//   -dp/dz - rho_g g = (1 - eps) K(eps, U/eps) U / eps^2,
// which for Gidaspow is exactly Ergun's 150 phi^2 mu U/(eps^3 d^2) + 1.75 phi rho U^2/(eps^3 d).
struct PackedBed {
  double interior_gradient = 0;    // -dp/dz - rho g between interior cells
  double column_force_Pa = 0;      // A (p_bottom - p_top) - rho g A int eps dz, over the area A
  double particle_force_Pa = 0;    // sum of drag + pressure-gradient force on the particles / A
  double diameter = 0, superficial = 0, density = 0, viscosity = 0;
};

PackedBed run_packed_bed(const DragModel& drag, double superficial) {
  const double h = 2e-3, s = h / 2, d = std::cbrt(0.5 * 6 / std::numbers::pi) * s;
  const Grid grid({{4, 4, 30}, {0, 0, 0}, {4 * h, 4 * h, 30 * h}});
  Boundaries bc;
  bc.background_velocity_m_s = superficial;
  bc.x_walls = bc.y_walls = SideWall::free_slip;
  const GasProperties gas;
  GasSolver solver(grid, gas, bc);
  std::vector<Vec3> x, v;
  for (int k = 0; k < 40; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) x.push_back({(i + 0.5) * s, (j + 0.5) * s, 0.010 + (k + 0.5) * s});
  v.assign(x.size(), {});
  const std::vector<double> r(x.size(), d / 2);
  Coupling coupling(grid, drag);
  coupling.deposit({x, v, r});
  solver.initialise_void_fraction(coupling.void_fraction());
  MomentumExchange exchange(grid);
  ParticleForces f;
  double previous = 0;
  for (int step = 0; step < 3000; ++step) {
    f = coupling.forces({x, v, r}, solver, exchange);
    solver.step(0.9 * solver.max_stable_dt(), &exchange);
    const double dp = solver.pressure()[grid.cell(0, 0, 0)];
    if (step > 50 && std::abs(dp - previous) < 1e-9 * std::abs(dp)) break;
    previous = dp;
  }
  f = coupling.forces({x, v, r}, solver, exchange);
  PackedBed bed{0, 0, 0, d, superficial, solver.density(), gas.viscosity_Pa_s};
  const auto& p = solver.pressure();
  const double g_rho = solver.density() * kGravity;
  bed.interior_gradient = (p[grid.cell(1, 1, 7)] - p[grid.cell(1, 1, 22)]) / (15 * h) - g_rho;
  double eps_integral = 0;  // trapezoid between the bottom and top cell centres
  for (int k = 0; k < 29; ++k)
    eps_integral += 0.5 * h * (solver.void_fraction()[grid.cell(1, 1, k)] + solver.void_fraction()[grid.cell(1, 1, k + 1)]);
  bed.column_force_Pa = p[grid.cell(1, 1, 0)] - p[grid.cell(1, 1, 29)] - g_rho * eps_integral;
  for (size_t n = 0; n < x.size(); ++n) bed.particle_force_Pa += f.drag[n].z + f.pressure_gradient[n].z;
  bed.particle_force_Pa /= grid.face_area(2) * 16;
  return bed;
}

double ergun_gradient(const PackedBed& b, double eps) {
  const double phi = 1 - eps, u = b.superficial, d = b.diameter;
  return 150 * phi * phi * b.viscosity * u / (eps * eps * eps * d * d) + 1.75 * phi * b.density * u * u / (eps * eps * eps * d);
}

double law_gradient(const DragModel& drag, const PackedBed& b, double eps) {
  const double phi = 1 - eps, u = b.superficial;
  return phi * drag.coefficient({eps, u / eps, b.diameter, b.density, b.viscosity}) * u / (eps * eps);
}

// Re_p = rho U d / mu = 13: both Ergun terms count (the inertial one is 20% of the drop). Tolerances: the
// interior is uniform and steady to 1e-9, so the solver must reproduce the law to 0.1%; the column balance
// differs from the particle sum only through the smeared bed ends, where the particles see cell-centre
// averages of the face velocities and pressure gradients: 1%.
TEST(PackedBed, GidaspowBedPressureDropIsErgun) {
  const GidaspowDrag drag;
  const PackedBed bed = run_packed_bed(drag, 0.2);
  const double ergun = ergun_gradient(bed, 0.5);
  std::printf("gidaspow: -dp/dz %.3f Pa/m, Ergun %.3f Pa/m (rel. %.2e); column %.4f Pa, particles %.4f Pa\n",
              bed.interior_gradient, ergun, bed.interior_gradient / ergun - 1, bed.column_force_Pa, bed.particle_force_Pa);
  EXPECT_NEAR(bed.interior_gradient / ergun, 1.0, 1e-3);
  EXPECT_NEAR(bed.particle_force_Pa / bed.column_force_Pa, 1.0, 0.01);
}

// BVK is the spouted bed's law. It is not Ergun: at low Re it is Carman-Kozeny (180 instead of Ergun's
// 150, times 1.026 for its eps^2 (1 + 1.5 sqrt(phi)) term at eps = 0.5: 1.231 x Ergun), and its inertial
// term is weaker than Ergun's 1.75, so the ratio falls with Re from 1.231 towards 1 (1.098 at Re_p = 13).
// The solver must reproduce BVK itself to 0.1%.
TEST(PackedBed, BvkBedPressureDropIsTheBvkLawAndAboveErgun) {
  const BvkDrag drag;
  const PackedBed bed = run_packed_bed(drag, 0.2);
  const double bvk = law_gradient(drag, bed, 0.5), ergun = ergun_gradient(bed, 0.5);
  std::printf("bvk: -dp/dz %.3f Pa/m, BVK %.3f Pa/m (rel. %.2e), Ergun %.3f Pa/m (BVK/Ergun %.3f)\n",
              bed.interior_gradient, bvk, bed.interior_gradient / bvk - 1, ergun, bvk / ergun);
  EXPECT_NEAR(bed.interior_gradient / bvk, 1.0, 1e-3);
  EXPECT_GT(bvk / ergun, 1.0);
  EXPECT_LT(bvk / ergun, 1.231);
  EXPECT_NEAR(bed.particle_force_Pa / bed.column_force_Pa, 1.0, 0.01);
}

}  // namespace

// Particles and gas together: the kernel conserves particle volume, a single particle in an up-flow
// reaches its drag law's terminal slip, a fixed packed bed's pressure drop is the drag law's (Ergun for
// Gidaspow) and equals the fluid force summed over its particles.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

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

// Everything deposit() and forces() produce, for comparing thread counts.
struct CouplingResult {
  std::vector<double> eps, beta, beta_velocity, drag, pressure_force, eps_seen;
  double clipped = 0, on_grid = 0;
};

struct RandomBed {
  std::vector<Vec3> x, v;
  std::vector<double> r;
};

// 6,000 beads of 0.5-2 mm in a box of 1 cm cells, a fifth of them (with `packed`) in a cluster dense
// enough to be clipped at min_void_fraction.
RandomBed random_bed(bool packed) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> ux(0, 0.10), uy(0, 0.08), uz(0, 0.20), ur(0.5e-3, 2e-3), uv(-0.2, 0.2),
      cluster(0.0, 0.01);
  RandomBed bed;
  for (int p = 0; p < 6000; ++p) {
    bed.x.push_back(packed && p % 5 == 0 ? Vec3{0.05 + cluster(rng), 0.04 + cluster(rng), 0.02 + cluster(rng)}
                                         : Vec3{ux(rng), uy(rng), uz(rng)});
    bed.v.push_back({uv(rng), uv(rng), uv(rng)});
    bed.r.push_back(ur(rng));
  }
  return bed;
}

const Grid kBedGrid({{10, 8, 20}, {0, 0, 0}, {0.10, 0.08, 0.20}});

// A gas that has flowed through the bed for two coupled steps (velocity and pressure gradient vary from
// cell to cell), on its own Coupling.
GasSolver flowing_gas(const RandomBed& bed) {
  Boundaries bc;
  bc.background_velocity_m_s = 0.8;
  bc.patches.push_back({"jet", 0.04, 0.06, 0.03, 0.05, 5.0});
  GasSolver gas(kBedGrid, GasProperties{}, bc);
  const BvkDrag drag;
  Coupling coupling(kBedGrid, drag);
  MomentumExchange exchange(kBedGrid);
  coupling.deposit({bed.x, bed.v, bed.r});
  gas.initialise_void_fraction(coupling.void_fraction());
  for (int s = 0; s < 2; ++s) {
    coupling.forces({bed.x, bed.v, bed.r}, gas, exchange);
    gas.set_void_fraction(coupling.void_fraction());
    gas.step(0.5 * gas.max_stable_dt(), &exchange);
  }
  return gas;
}

CouplingResult couple(const ParticleView& view, const GasSolver& gas, int threads) {
  const BvkDrag drag;
  CouplingSettings settings;
  settings.threads = threads;
  Coupling coupling(kBedGrid, drag, settings);
  MomentumExchange exchange(kBedGrid);
  coupling.deposit(view);
  const ParticleForces f = coupling.forces(view, gas, exchange);
  CouplingResult out;
  out.eps = coupling.void_fraction();
  out.beta = exchange.beta;
  for (const auto& c : exchange.beta_velocity) out.beta_velocity.insert(out.beta_velocity.end(), c.begin(), c.end());
  for (size_t p = 0; p < view.positions.size(); ++p)
    for (int a = 0; a < 3; ++a) {
      out.drag.push_back(f.drag[p][a]);
      out.pressure_force.push_back(f.pressure_gradient[p][a]);
    }
  out.eps_seen = f.void_fraction;
  out.clipped = coupling.clipped_solids_volume();
  out.on_grid = coupling.solids_volume_on_grid();
  return out;
}

// max |a - b| relative to max |b|.
double relative_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0, scale = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    worst = std::max(worst, std::abs(a[i] - b[i]));
    scale = std::max(scale, std::abs(b[i]));
  }
  return scale > 0 ? worst / scale : worst;
}

// The chunks' cell sums are added in chunk order whatever thread ran them: 1, 2 and 3 threads (and "all"
// with its timing-based choice) give the same bits.
TEST(Coupling, ThreadCountDoesNotChangeABit) {
  const RandomBed bed = random_bed(true);
  const ParticleView view{bed.x, bed.v, bed.r};
  const GasSolver gas = flowing_gas(bed);
  const CouplingResult serial = couple(view, gas, 1);
  ASSERT_GT(serial.clipped, 0) << "the packed cluster should be clipped at min_void_fraction";
  for (int threads : {2, 3, 0}) {
    const CouplingResult parallel = couple(view, gas, threads);
    EXPECT_EQ(parallel.eps, serial.eps) << threads;
    EXPECT_EQ(parallel.beta, serial.beta) << threads;
    EXPECT_EQ(parallel.beta_velocity, serial.beta_velocity) << threads;
    EXPECT_EQ(parallel.drag, serial.drag) << threads;
    EXPECT_EQ(parallel.pressure_force, serial.pressure_force) << threads;
    EXPECT_EQ(parallel.eps_seen, serial.eps_seen) << threads;
    EXPECT_EQ(parallel.clipped, serial.clipped) << threads;
    EXPECT_EQ(parallel.on_grid, serial.on_grid) << threads;
  }
}

// The 6,000 particles make four chunks of 1,500; each chunk alone (fewer than 4,000 particles: one chunk,
// the plain serial loop) gives that chunk's particle forces exactly, and the four together's solids and
// exchange are the chunks' sums to round-off.
TEST(Coupling, ChunksAddUpToTheSerialLoopsToRoundOff) {
  const RandomBed bed = random_bed(false);
  const GasSolver gas = flowing_gas(bed);
  const CouplingResult all = couple({bed.x, bed.v, bed.r}, gas, 2);
  ASSERT_EQ(all.clipped, 0);
  const size_t cells = kBedGrid.cell_count(), chunk = bed.x.size() / static_cast<size_t>(Coupling::kChunks);
  std::vector<double> solid(cells, 0.0), beta(cells, 0.0), beta_velocity(3 * cells, 0.0), drag, pressure_force;
  for (size_t t = 0; t < static_cast<size_t>(Coupling::kChunks); ++t) {
    const auto from = static_cast<long>(t * chunk), to = static_cast<long>((t + 1) * chunk);
    const std::vector<Vec3> x(bed.x.begin() + from, bed.x.begin() + to), v(bed.v.begin() + from, bed.v.begin() + to);
    const std::vector<double> r(bed.r.begin() + from, bed.r.begin() + to);
    const CouplingResult part = couple({x, v, r}, gas, 1);
    for (size_t c = 0; c < cells; ++c) {
      solid[c] += 1 - part.eps[c];
      beta[c] += part.beta[c];
      for (int a = 0; a < 3; ++a) beta_velocity[a * cells + c] += part.beta_velocity[a * cells + c];
    }
    drag.insert(drag.end(), part.drag.begin(), part.drag.end());
    pressure_force.insert(pressure_force.end(), part.pressure_force.begin(), part.pressure_force.end());
  }
  std::vector<double> all_solid(cells);
  for (size_t c = 0; c < cells; ++c) all_solid[c] = 1 - all.eps[c];
  EXPECT_LT(relative_difference(all_solid, solid), 1e-13);
  EXPECT_LT(relative_difference(all.beta, beta), 1e-13);
  EXPECT_LT(relative_difference(all.beta_velocity, beta_velocity), 1e-13);
  EXPECT_EQ(all.drag, drag);
  EXPECT_EQ(all.pressure_force, pressure_force);
}

// On threads the error still names the first bad particle (the serial loop's), and a failed deposit leaves
// no stale solids behind: the next good deposit gives the serial void fraction.
TEST(Coupling, ThreadedDepositNamesTheFirstBadParticleAndRecovers) {
  const Grid grid({{6, 5, 8}, {0, 0, 0}, {0.03, 0.025, 0.04}});
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(0, 0.03), uy(0, 0.025), uz(0, 0.04);
  std::vector<Vec3> x, v(4000);
  for (int p = 0; p < 4000; ++p) x.push_back({ux(rng), uy(rng), uz(rng)});
  const std::vector<double> r(4000, 0.5e-3);
  const BvkDrag drag;
  CouplingSettings settings;
  settings.threads = 2;
  Coupling threaded(grid, drag, settings), serial(grid, drag);
  serial.deposit({x, v, r});
  std::vector<Vec3> bad = x;
  bad[2500] = {0.031, 0.01, 0.01};  // second thread's chunk
  bad[3900] = {0.01, -0.001, 0.01};
  try {
    threaded.deposit({bad, v, r});
    ADD_FAILURE() << "no error";
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("particle 2500 "), std::string::npos) << e.what();
  }
  MomentumExchange exchange(grid);
  const GasSolver gas(grid, GasProperties{}, Boundaries{});
  EXPECT_THROW(threaded.forces({bad, v, r}, gas, exchange), cor::Error) << "forces() after a failed deposit";
  threaded.deposit({x, v, r});
  EXPECT_LT(relative_difference(threaded.void_fraction(), serial.void_fraction()), 1e-14);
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

// The coupled CFD-DEM driver on a small bed of the spouted bed's glass beads (4.04 mm, 2526 kg/m^3, k = 800
// N/m): the bed fluidizes at the Wen-Yu minimum fluidization velocity. The bed is settled once without gas
// and restarted from the settled positions for each superficial velocity.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "cor/cfd/coupled.hpp"
#include "cor/common/error.hpp"
#include "cor/dem/insertion.hpp"
#include "cor/dem/restitution.hpp"

#include "sanitized.hpp"

namespace {

using namespace cor::cfd;
namespace dem = cor::dem;

constexpr double kGravity = 9.81;
constexpr double kDiameter = 4.04e-3, kDensity = 2526, kStiffness = 800;
#ifdef COR_TEST_SANITIZED
constexpr int kCellsX = 6, kCellsY = 3, kLayers = 12;  // 252 particles under the sanitizers (10-50x slower)
#else
constexpr int kCellsX = 8, kCellsY = 4, kLayers = 18;  // 648 particles, a bed ~6 cells high
#endif
constexpr int kCellsZ = 22;
constexpr double kCell = 1.5 * kDiameter;  // the coupling's design cell size

GridSpec bed_grid() {
  return {{kCellsX, kCellsY, kCellsZ}, {0, 0, 0}, {kCellsX * kCell, kCellsY * kCell, kCellsZ * kCell}};
}

std::shared_ptr<const dem::RestitutionModel> constant_e(double e) {
  dem::RestitutionSpec spec;
  spec.constant_e = e;
  return dem::make_restitution(spec, {"glass"});
}

dem::SimulationSetup bed_setup(std::vector<dem::Vec3> positions) {
  const GridSpec g = bed_grid();
  dem::SimulationSetup s;
  for (const dem::Vec3& x : positions) {
    dem::Particle p;
    p.position = x;
    p.radius_m = 0.5 * kDiameter;
    p.density_kg_m3 = kDensity;
    s.particles.push_back(p);
  }
  s.walls = dem::box_walls({g.lo.x, g.lo.y, g.lo.z}, {g.hi.x, g.hi.y, g.hi.z}, 0, false);
  s.contact.kn_N_per_m = kStiffness;
  s.contact.kt_N_per_m = 2.0 / 7.0 * kStiffness;
  s.contact.mu = 0.1;
  s.restitution = constant_e(0.9);
  // Restarts from a settled bed keep its resting overlaps (weight of ~20 layers / k: ~2% of r); the
  // contact histories start afresh, which a bed at rest does not notice.
  s.overlap_tolerance = 0.05;
  s.threads = 1;  // two threads on a shared 2-core machine wait at every barrier
  return s;
}

// A perturbed lattice poured into the box and left to settle (no gas) for 0.4 s: the packed bed all runs
// start from.
std::vector<dem::Vec3> settled_bed() {
  const GridSpec g = bed_grid();
  dem::LatticeSpec lattice;
  lattice.spacing_m = 1.1 * kDiameter;
  lattice.region_lo = {0.6 * kDiameter, 0.6 * kDiameter, 0.6 * kDiameter};
  lattice.region_hi = {g.hi.x - 0.6 * kDiameter, g.hi.y - 0.6 * kDiameter, 0.6 * kDiameter + kLayers * lattice.spacing_m};
  std::vector<dem::Vec3> points = dem::lattice_points(lattice);
  dem::perturb_mt19937(points, {0.05 * kDiameter, 0.05 * kDiameter, 0.05 * kDiameter}, 3);
  dem::Simulation sim(bed_setup(points));
  sim.run(static_cast<long>(0.4 / sim.dt()));
  return sim.positions();
}

struct BedRun {
  double dp_over_weight = 0;  // time-mean pressure drop / buoyant bed weight per area
  double expansion = 0;       // bed height over the settled one
};

// Superficial velocity U through the whole floor for `duration` s; averages over the last third.
BedRun run_bed(const std::vector<dem::Vec3>& settled, const DragModel& drag, double u, double duration) {
  dem::Simulation sim(bed_setup(settled));
  Boundaries b;
  b.background_velocity_m_s = u;
  b.x_walls = b.y_walls = SideWall::free_slip;  // 4-8 cells across: no-slip walls would channel the gas
  GasSolver gas(Grid(bed_grid()), GasProperties{}, b);
  CoupledSettings cs;
  cs.dem_steps_per_gas_step = 10;
  CoupledSimulation cpl(sim, gas, drag, cs);
  BedRun r;
  const double h0 = cpl.sample().bed_height_m, weight = cpl.bed_weight_per_area_Pa();
  const long steps = static_cast<long>(duration / cpl.gas_dt()), from = 2 * steps / 3;
  double dp = 0, h = 0;
  for (long n = 0; n < steps; ++n) {
    cpl.step();
    if (n < from) continue;
    const BedSample s = cpl.sample();
    dp += s.pressure_drop_Pa;
    h += s.bed_height_m;
  }
  r.dp_over_weight = dp / static_cast<double>(steps - from) / weight;
  r.expansion = h / static_cast<double>(steps - from) / h0;
  return r;
}

// Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7, Ar = d^3 rho_g (rho_p - rho_g) g / mu^2.
double wen_yu_umf(double d, double rho_p, double rho_g, double mu) {
  const double ar = d * d * d * rho_g * (rho_p - rho_g) * kGravity / (mu * mu);
  return (std::sqrt(33.7 * 33.7 + 0.0408 * ar) - 33.7) * mu / (rho_g * d);
}

// U at which the drag law carries the buoyant weight of a bed of void fraction eps at rest:
// K(eps, Re) U / eps^2 = (rho_p - rho_g) g, Re = rho_g U d / mu (Model A; see docs/cfd.md).
double drag_law_umf(const DragModel& drag, double eps, double d, double rho_p, double rho_g, double mu) {
  double lo = 0, hi = 50;
  for (int it = 0; it < 200; ++it) {
    const double u = 0.5 * (lo + hi);
    const double k = drag.coefficient({eps, u / eps, d, rho_g, mu});
    (k * u / (eps * eps) > (rho_p - rho_g) * kGravity ? hi : lo) = u;
  }
  return 0.5 * (lo + hi);
}

// Where the fixed-bed curve through two points, dp/W = a U + b U^2 (Ergun's form: viscous plus inertial),
// reaches the bed weight: the minimum fluidization velocity as a pressure-drop diagram defines it.
double fixed_bed_crossing(double u1, double r1, double u2, double r2) {
  const double b = (r2 / u2 - r1 / u1) / (u2 - u1), a = r1 / u1 - b * u1;
  if (std::abs(b) < 1e-12) return 1 / a;
  return (-a + std::sqrt(a * a + 4 * b)) / (2 * b);
}

TEST(Coupled, SmallBedFluidizesAtWenYuMinimumFluidizationVelocity) {
  const auto start = std::chrono::steady_clock::now();
  const GasProperties air;
  const double rho_g = air.density_kg_m3(), mu = air.viscosity_Pa_s;
  const WenYuDrag drag;
  const double umf_correlation = wen_yu_umf(kDiameter, kDensity, rho_g, mu);
  const std::vector<dem::Vec3> settled = settled_bed();
  // The reference: the superficial velocity at which Wen-Yu drag carries the buoyant weight of this bed at
  // its own void fraction (the correlation assumes eps_mf ~ 0.415, 1/eps^3 = 14; a 12 x 6 d box packs
  // looser near its walls, and U_mf ~ eps^3.65 / (1 - eps) here).
  const double solid_fraction = [&] {
    dem::Simulation sim(bed_setup(settled));
    Boundaries b;
    GasSolver gas(Grid(bed_grid()), air, b);
    return CoupledSimulation(sim, gas, drag).bed_solid_fraction();
  }();
  const double umf = drag_law_umf(drag, 1 - solid_fraction, kDiameter, kDensity, rho_g, mu);
  // A packed bed's gas is steady within milliseconds (0.12 s is ample); fluidizing takes ~0.1-0.2 s.
  const BedRun low = run_bed(settled, drag, 0.5 * umf, 0.12);
  const BedRun mid = run_bed(settled, drag, 0.8 * umf, 0.12);
  const BedRun high = run_bed(settled, drag, 1.5 * umf, 0.3);
  const double umf_sim = fixed_bed_crossing(0.5 * umf, low.dp_over_weight, 0.8 * umf, mid.dp_over_weight);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("particles %zu, solid fraction %.3f, U_mf: Wen-Yu drag at the bed's eps %.3f m/s, simulated %.3f m/s, "
              "Wen-Yu correlation %.3f m/s\n", settled.size(), solid_fraction, umf, umf_sim, umf_correlation);
  std::printf("dp/W at 0.5, 0.8, 1.5 U_mf: %.3f %.3f %.3f; expansion %.3f %.3f %.3f; %.1f s\n", low.dp_over_weight,
              mid.dp_over_weight, high.dp_over_weight, low.expansion, mid.expansion, high.expansion, secs);
  // The criterion: U_mf within 15% of Wen-Yu's. The crossing extrapolates from packed-bed points
  // (0.5 and 0.8 U_mf); the kernel smears the bed's top over a cell and the walls loosen it, which the
  // bed-mean eps of the reference does not see: a few percent.
  EXPECT_NEAR(umf_sim / umf, 1.0, 0.15);
  // Below U_mf the bed stays packed; above it the gas carries the weight (dp = W; wall friction and the
  // floor contacts of a bubbling 5-cell bed keep it a few percent below, its fluctuation averages over
  // 0.1 s) and the bed expands.
  EXPECT_LT(mid.dp_over_weight, 0.85);
  EXPECT_LT(mid.expansion, 1.01);
  EXPECT_NEAR(high.dp_over_weight, 1.0, 0.1);
  EXPECT_GT(high.expansion, 1.02);
}

}  // namespace

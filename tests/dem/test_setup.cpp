// Case files, insertion and the neighbour list.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>
#include <set>

#include "cor/common/error.hpp"
#include "cor/dem/case.hpp"
#include "cor/dem/insertion.hpp"
#include "cor/dem/neighbor.hpp"
#include "cor/dem/restitution.hpp"
#include "cor/dem/simulation.hpp"
#include "helpers.hpp"

using namespace cor::dem;
using cor::dem::testing::lsd;

// The peer benchmark starts from LIGGGHTS's own initial state. Reference values from the peer's
// `write_dump all custom init.dump id type radius x y z` (format %.17g) after create_atoms/displace_atoms
// of ../shared/bench/peers/liggghts_settle.in: 7840 atoms; atom 1 at (0.0032342672742131482,
// 0.0027300777003774783, 0.0092159102442748442); sums of x, y, z 329.318602767821, 329.2447187758787,
// 987.8172662076597; highest z 0.24339622822850768. 7839 of the 7840 dump positions agree bit for bit,
// one differs by one ulp, so the sums agree to ~1e-15 relative.
TEST(Insertion, LammpsLatticeAndPerturbationReproduceThePeer) {
  const Case c = load_case(COR_SOURCE_DIR "/data_samples/dem/peer_settle.json");
  const auto& particles = c.setup.particles;
  ASSERT_EQ(particles.size(), 7840u);
  double sx = 0, sy = 0, sz = 0, top = 0;
  bool found_first = false;
  for (const Particle& p : particles) {
    sx += p.position.x, sy += p.position.y, sz += p.position.z, top = std::max(top, p.position.z);
    found_first |= p.position.x == 0.0032342672742131482 && p.position.y == 0.0027300777003774783 &&
                   p.position.z == 0.0092159102442748442;
  }
  EXPECT_TRUE(found_first);
  EXPECT_NEAR(sx, 329.318602767821, 1e-11);
  EXPECT_NEAR(sy, 329.2447187758787, 1e-11);
  EXPECT_NEAR(sz, 987.8172662076597, 1e-11);
  EXPECT_DOUBLE_EQ(top, 0.24339622822850768);
  EXPECT_EQ(c.setup.walls.size(), 5u);
  EXPECT_EQ(c.steps, 40000);
}

TEST(Case, RefusesUnknownFieldsAndBadValues) {
  const nlohmann::json good = nlohmann::json::parse(R"({
    "domain": {"lo": [0, 0, 0], "hi": [0.1, 0.1, 0.1]},
    "walls": [{"type": "box", "lo": [0, 0, 0], "hi": [0.1, 0.1, 0.1], "material": "steel"}],
    "particles": [{"insert": "lattice", "spacing_m": 0.01, "region_lo": [0, 0, 0], "region_hi": [0.1, 0.1, 0.1],
                   "diameter_m": 0.004, "density_kg_m3": 2500}],
    "contact": {"kn_N_per_m": 1e4, "mu": 0.3},
    "restitution": {"kind": "constant", "e": 0.9},
    "time": {"steps": 10}})");
  EXPECT_EQ(case_from_json(good, ".", "good").setup.particles.size(), 1000u);
  auto fails_with = [&](const std::string& pointer, const nlohmann::json& value, const std::string& message) {
    nlohmann::json j = good;
    j[nlohmann::json::json_pointer(pointer)] = value;
    try {
      case_from_json(j, ".", "bad");
      ADD_FAILURE() << pointer << " accepted";
    } catch (const cor::Error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  fails_with("/contact/kn_N_per_m", 0, "normal stiffness");
  fails_with("/contact/kn_N_per_m", -5, "normal stiffness");
  fails_with("/contact/mu", -0.1, "mu must be >= 0");
  fails_with("/restitution/e", 1.2, "(0, 1]");
  fails_with("/restitution/e", 0, "(0, 1]");
  fails_with("/restitution/kind", "magic", "restitution.kind: unknown restitution kind 'magic' (known: constant, table, thornton)");
  fails_with("/restitution/table", "t.json", "restitution: unknown field 'table'");  // not a constant kind's
  fails_with("/contact/model", "hertz", "contact.model: unknown contact law 'hertz' (known: lsd, hertz_mindlin)");
  fails_with("/contact/kn", 1e4, "unknown field 'kn'");
  fails_with("/time/stepz", 3, "unknown field");
  fails_with("/particles/0/insert", "cloud", "must be \"lattice\" or \"file\"");
  fails_with("/restitution/wall_e", 1.5, "(0, 1]");
  fails_with("/wall_contact", nlohmann::json{{"kn", 1e4}}, "unknown field 'kn'");
  fails_with("/wall_contact", nlohmann::json{{"mu", -1}}, "mu must be >= 0");
  // A wall contact inherits what it does not give: here k_n and k_t/k_n from the particles' contact.
  nlohmann::json walls = good;
  walls["wall_contact"] = {{"mu", 0.1}, {"kn_N_per_m", 2e4}};
  const auto wall = case_from_json(walls, ".", "walls").setup.wall_contact;
  ASSERT_TRUE(wall.has_value());
  EXPECT_EQ(lsd(*wall).mu, 0.1);
  EXPECT_EQ(lsd(*wall).kn_N_per_m, 2e4);
  EXPECT_NEAR(lsd(*wall).kt_N_per_m, 2.0 / 7.0 * 2e4, 1e-9);
  nlohmann::json table = good;
  table["restitution"] = {{"kind", "table"}};
  table["particles"][0]["material"] = "unobtainium";
  try {
    case_from_json(table, ".", "bad");
    ADD_FAILURE() << "unknown material accepted";
  } catch (const cor::Error& e) {
    EXPECT_NE(std::string(e.what()).find("unobtainium"), std::string::npos) << e.what();
  }
}

// The damping's two options: each on its own, and damping_at_half_step as the shorthand for both off
// (the peers' damping), which refuses to be combined with either.
TEST(Case, ReadsTheTwoDampingOptions) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "domain": {"lo": [0, 0, 0], "hi": [0.1, 0.1, 0.1]},
    "particles": [{"insert": "lattice", "spacing_m": 0.05, "region_lo": [0, 0, 0], "region_hi": [0.1, 0.1, 0.1],
                   "diameter_m": 0.004, "density_kg_m3": 2500}],
    "contact": {"kn_N_per_m": 1e4, "mu": 0.3},
    "restitution": {"kind": "constant", "e": 0.9},
    "time": {"steps": 10}})");
  auto options = [&](const nlohmann::json& contact_extra) {
    nlohmann::json c = j;
    for (const auto& [key, value] : contact_extra.items()) c["contact"][key] = value;
    const SimulationSetup s = case_from_json(c, ".", "t").setup;
    return std::pair{s.damping_at_full_step, s.damping_window};
  };
  EXPECT_EQ(options(nlohmann::json::object()), std::pair(true, true));
  EXPECT_EQ(options({{"damping_window", false}}), std::pair(true, false));
  EXPECT_EQ(options({{"damping_at_full_step", false}}), std::pair(false, true));
  EXPECT_EQ(options({{"damping_at_half_step", true}}), std::pair(false, false));
  EXPECT_THROW(options({{"damping_at_half_step", true}, {"damping_window", true}}), cor::Error);
}

// The Verlet list must hold exactly the pairs within r_i + r_j + skin (checked against all pairs).
TEST(NeighborList, MatchesBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 0.05), r(0.0005, 0.002);
  std::vector<Vec3> x(3000);
  std::vector<double> radii(x.size());
  for (size_t i = 0; i < x.size(); ++i) x[i] = {u(rng), u(rng), 0.3 * u(rng)}, radii[i] = r(rng);
  const double skin = 0.0008;
  for (int threads : {1, 2}) {
    NeighborList list;
    list.build(x, radii, skin, threads);
    std::set<std::pair<int, int>> listed;
    for (size_t p = 0; p < list.size(); ++p) listed.insert({list.first(p), list.second(p)});
    EXPECT_EQ(listed.size(), list.size());
    std::set<std::pair<int, int>> expected;
    for (int i = 0; i < static_cast<int>(x.size()); ++i)
      for (int j = i + 1; j < static_cast<int>(x.size()); ++j) {
        const double cut = radii[i] + radii[j] + skin;
        if (norm2(x[i] - x[j]) < cut * cut) expected.insert({i, j});
      }
    EXPECT_EQ(listed, expected) << threads << " threads";
  }
}

// A rebuild hands each surviving pair's history over (springs and the e fixed at first overlap).
TEST(NeighborList, RebuildKeepsHistory) {
  std::vector<Vec3> x{{0, 0, 0}, {0.0039, 0, 0}, {0.02, 0, 0}};
  std::vector<double> radii{0.002, 0.002, 0.002};
  NeighborList list;
  list.build(x, radii, 0.001, 1);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_FALSE(list.touching(0));  // a new list has no contacts
  list.touching_data()[0] = 1;      // as the force loop marks a contact
  list.history(0).e = 0.42;
  x[2] = {0.0079, 0, 0};
  list.build(x, radii, 0.001, 2);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_TRUE(list.touching(0));
  EXPECT_DOUBLE_EQ(list.history(0).e, 0.42);
  EXPECT_FALSE(list.touching(1));
}

// A packed bed of 2548 beads (14 x 14 x 13, touching) in a closed box, stirred with random velocities of
// up to 0.3 m/s: contacts form, break and slide.
SimulationSetup stirred_bed() {
  SimulationSetup s;
  lsd(s.contact).kn_N_per_m = 1e4;
  lsd(s.contact).kt_N_per_m = 2.0 / 7.0 * 1e4;
  lsd(s.contact).mu = 0.3;
  s.restitution = make_restitution(RestitutionSpec::constant(0.7), {"default"});
  const double r = 0.002, a = 2 * r;
  s.walls = box_walls({0, 0, 0}, {14 * a, 14 * a, 0.2}, 0, false);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int k = 0; k < 13; ++k)
    for (int j = 0; j < 14; ++j)
      for (int i = 0; i < 14; ++i) {
        Particle p;
        p.position = {(i + 0.5) * a, (j + 0.5) * a, (k + 0.5) * a};
        p.velocity = {u(rng), u(rng), u(rng)};
        p.radius_m = r;
        p.density_kg_m3 = 2500;
        s.particles.push_back(p);
      }
  return s;
}

// The threaded step (particles and pair rows shared out by cost, forces past a thread's rows through its
// spill buffer, the fused kick pass) must compute what one thread computes: a dense packed bed of 2548
// beads, well above the size where threads are used, stirred so that contacts form, break and slide, in
// a box. Expected: the same contacts and, over 400 steps, positions equal to rounding (summation order is
// the only difference; 1e-12 m is far below the 1e-6 m a missed or doubled pair force would give).
TEST(Threads, TwoThreadsComputeWhatOneComputes) {
  SimulationSetup one = stirred_bed(), two = stirred_bed();
  one.threads = 1;
  two.threads = 2;
  Simulation a(one), b(two);
  ASSERT_EQ(b.threads(), 2);
  for (int chunk = 0; chunk < 4; ++chunk) {
    a.run(100);
    b.run(100);
    EXPECT_EQ(a.particle_contacts(), b.particle_contacts());
    EXPECT_EQ(a.wall_contacts(), b.wall_contacts());
  }
  EXPECT_GT(a.particle_contacts(), 1000u);
  EXPECT_GT(a.wall_contacts(), 100u);
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, norm(a.positions()[i] - b.positions()[i]));
  EXPECT_LT(worst, 1e-12);
  EXPECT_NEAR(a.energies().total(), b.energies().total(), 1e-12 * std::abs(a.energies().total()));
}

// The step's flags alternate between two sets per thread by the step's number (PairTeam::begin_step):
// changing the thread count between calls of run, after an odd number of steps, must not let a thread
// read a set another thread left from an earlier step. Expected: a run switched between 1 and 2 threads
// after 7, 13, 5, ... steps stops with the error of the 1-thread run at the same step (the bed's top
// bead shot upwards leaves the domain), and before that keeps the same contacts.
TEST(Threads, SwitchingThreadCountsKeepsTheStepFlags) {
  auto setup = [] {
    SimulationSetup s = stirred_bed();
    s.domain = {{0, 0, 0}, {0.056, 0.056, 0.06}};
    s.particles.back().velocity = {0, 0, 5};  // top layer at z = 0.05: leaves after ~1000 steps
    return s;
  };
  SimulationSetup one = setup(), two = setup();
  one.threads = 1;
  two.threads = 2;
  Simulation a(one), b(two);
  auto error_of = [](Simulation& sim, long steps) -> std::string {
    try {
      sim.run(steps);
    } catch (const cor::Error& e) {
      return e.what();
    }
    return "";
  };
  const long chunks[] = {7, 13, 5, 1, 40, 3};
  std::string error_a, error_b;
  for (int k = 0; error_a.empty() && error_b.empty() && k < 400; ++k) {
    const long steps = chunks[k % 6];
    b.set_active_threads(k % 2 == 0 ? 2 : 1);
    error_a = error_of(a, steps);
    error_b = error_of(b, steps);
    if (error_a.empty() && error_b.empty()) {
      ASSERT_EQ(a.particle_contacts(), b.particle_contacts()) << "chunk " << k;
    }
  }
  ASSERT_NE(error_a.find("particle 2547 left the domain at step"), std::string::npos) << error_a;
  EXPECT_EQ(error_a, error_b);
  EXPECT_EQ(a.steps(), b.steps());
}

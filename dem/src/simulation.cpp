#include "cor/dem/simulation.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"
#include "cor/common/threads.hpp"
#include "pair_team.hpp"

namespace cor::dem {

namespace {

constexpr size_t kMinParticlesForThreads = 2000;

std::string vec_text(const Vec3& v) {
  return "(" + format_sig(v.x, 6) + ", " + format_sig(v.y, 6) + ", " + format_sig(v.z, 6) + ")";
}

// The setup's law for pairs and for walls (wall_contact must hold the same law).
ContactLaws make_laws(const SimulationSetup& s) {
  return std::visit(
      [&](const auto& pair) -> ContactLaws {
        using Parameters = std::decay_t<decltype(pair)>;
        using Law = typename Parameters::Law;
        const Parameters* wall = s.wall_contact ? std::get_if<Parameters>(&*s.wall_contact) : &pair;
        if (!wall)
          throw Error("wall_contact: contact law '" + std::string(contact_law_keyword(*s.wall_contact)) +
                      "' differs from the particles' '" + std::string(Parameters::keyword) +
                      "' (particle-particle and particle-wall contacts use one law)");
        return ContactLawPair<Law>{Law(pair), Law(*wall)};
      },
      s.contact);
}

}  // namespace

std::vector<PlaneWall> box_walls(const Vec3& lo, const Vec3& hi, int material, bool open_top) {
  std::vector<PlaneWall> walls{{"x_lo", lo, {1, 0, 0}, material}, {"x_hi", hi, {-1, 0, 0}, material},
                               {"y_lo", lo, {0, 1, 0}, material}, {"y_hi", hi, {0, -1, 0}, material},
                               {"z_lo", lo, {0, 0, 1}, material}};
  if (!open_top) walls.push_back({"z_hi", hi, {0, 0, -1}, material});
  return walls;
}

Simulation::Simulation(SimulationSetup setup)
    : setup_(std::move(setup)), laws_(make_laws(setup_)) {
  if (!setup_.restitution) throw Error("no restitution model given");
  if (!is_finite(setup_.gravity)) throw Error("gravity must be finite");
  walls_ = setup_.walls;
  if (walls_.size() > 32) throw Error("at most 32 walls are supported, the case has " + std::to_string(walls_.size()));
  for (PlaneWall& wall : walls_) {
    const double length = norm(wall.normal);
    if (!(length > 0) || !std::isfinite(length) || !is_finite(wall.point))
      throw Error("wall '" + wall.name + "' needs a finite point and a non-zero normal");
    wall.normal *= 1.0 / length;
    wall_normal_.push_back(wall.normal);
    wall_offset_.push_back(dot(wall.point, wall.normal));
  }
  initialise_particles();
  // Below a few thousand particles a step takes microseconds and thread start-up would dominate.
  team_ = std::make_unique<PairTeam>(
      x_.size() >= kMinParticlesForThreads || setup_.threads > 0 ? available_threads(setup_.threads) : 1);
  check_initial_overlaps();
  choose_time_step();
  skin_ = setup_.skin_m.value_or(0.0);
  if (!setup_.skin_m && !radius_.empty()) skin_ = 0.4 * *std::min_element(radius_.begin(), radius_.end());
  if (!(skin_ >= 0) || !std::isfinite(skin_)) throw Error("neighbour skin must be >= 0");
  wall_history_.assign(walls_.size() * x_.size(), ContactHistory{});
  wall_touching_.assign(x_.size(), 0);
  rebuild_list();
  // Forces at t = 0, which the first step's half kick needs (serially: it is done once).
  const int threads = team_->threads();
  team_->set_threads(1);
  partition_threads();
  team_->begin_step(0, 0);
  with_law([&](const auto& laws, auto full_step, auto window) {
    using Law = decltype(laws.pair);
    constexpr bool kFullStep = decltype(full_step)::value, kWindow = decltype(window)::value;
    own_particles<Law, kFullStep, kWindow, false>(laws.wall, 0, false);
    pair_forces<Law, kFullStep, kWindow>(laws.pair, 0);
  });
  finish_kick(0, false);
  team_->set_threads(threads);
  partition_threads();
  team_->rethrow_errors();
}

Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

int Simulation::threads() const { return team_->threads(); }
int Simulation::max_threads() const { return team_->max_threads(); }

template <typename Work>
void Simulation::with_law(Work&& work) {
  using Yes = std::true_type;
  using No = std::false_type;
  const bool full_step = setup_.damping_at_full_step, window = setup_.damping_window;
  std::visit(
      [&](const auto& laws) {
        if (full_step && window) work(laws, Yes{}, Yes{});
        else if (full_step) work(laws, Yes{}, No{});
        else if (window) work(laws, No{}, Yes{});
        else work(laws, No{}, No{});
      },
      laws_);
}

void Simulation::initialise_particles() {
  const size_t n = setup_.particles.size();
  const int materials = static_cast<int>(setup_.material_names.size());
  for (size_t i = 0; i < n; ++i) {
    const Particle& p = setup_.particles[i];
    const std::string who = "particle " + std::to_string(i);
    if (!(p.radius_m > 0) || !std::isfinite(p.radius_m)) throw Error(who + ": radius must be > 0");
    if (!(p.density_kg_m3 > 0) || !std::isfinite(p.density_kg_m3)) throw Error(who + ": density must be > 0");
    if (p.material < 0 || p.material >= materials) throw Error(who + ": material index out of range");
    if (!is_finite(p.position) || !is_finite(p.velocity) || !is_finite(p.angular_velocity))
      throw Error(who + ": position and velocities must be finite");
    if (!std::isfinite(p.temperature_K) || p.temperature_K < 0) throw Error(who + ": temperature must be >= 0 K");
    for (int a = 0; a < 3; ++a) {
      const double c = a == 0 ? p.position.x : a == 1 ? p.position.y : p.position.z;
      const double lo = a == 0 ? setup_.domain.lo.x : a == 1 ? setup_.domain.lo.y : setup_.domain.lo.z;
      const double hi = a == 0 ? setup_.domain.hi.x : a == 1 ? setup_.domain.hi.y : setup_.domain.hi.z;
      if (c < lo || c > hi) throw Error(who + " starts outside the domain at " + vec_text(p.position));
    }
    const double mass = p.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * std::pow(p.radius_m, 3);
    x_.push_back(p.position);
    v_.push_back(p.velocity);
    w_.push_back(p.angular_velocity);
    radius_.push_back(p.radius_m);
    mass_.push_back(mass);
    inv_mass_.push_back(1.0 / mass);
    inv_inertia_.push_back(1.0 / (0.4 * mass * p.radius_m * p.radius_m));  // solid sphere
    temperature_.push_back(p.temperature_K);
    material_.push_back(p.material);
    id_.push_back(static_cast<int>(i));
  }
  for (const PlaneWall& wall : walls_)
    if (wall.material < 0 || wall.material >= materials) throw Error("wall '" + wall.name + "': material index out of range");
  f_.assign(n, Vec3{});
  torque_.assign(n, Vec3{});
  v_predicted_ = v_;
  w_predicted_ = w_;
  setup_.particles.clear();
  setup_.particles.shrink_to_fit();
}

void Simulation::check_initial_overlaps() const {
  // A neighbour list with zero skin lists exactly the overlapping pairs.
  NeighborList overlaps;
  overlaps.build(x_, radius_, 0.0, team_->threads());
  for (size_t p = 0; p < overlaps.size(); ++p) {
    const int i = overlaps.first(p), j = overlaps.second(p);
    const double overlap = radius_[i] + radius_[j] - norm(x_[i] - x_[j]);
    if (overlap > setup_.overlap_tolerance * std::min(radius_[i], radius_[j]))
      throw Error("particles " + std::to_string(i) + " and " + std::to_string(j) + " overlap by " +
                  format_sig(overlap, 4) + " m at the start (tolerance " + format_sig(setup_.overlap_tolerance, 3) +
                  " of the smaller radius)");
  }
  for (const PlaneWall& wall : walls_)
    for (size_t i = 0; i < x_.size(); ++i) {
      const double overlap = radius_[i] - dot(x_[i] - wall.point, wall.normal);
      if (overlap > setup_.overlap_tolerance * radius_[i])
        throw Error("particle " + std::to_string(i) + " overlaps wall '" + wall.name + "' by " + format_sig(overlap, 4) +
                    " m at the start");
    }
}

void Simulation::choose_time_step() {
  if (x_.empty()) throw Error("the case has no particles");
  std::vector<double> masses = mass_;
  std::sort(masses.begin(), masses.end());
  std::vector<double> radii = radius_;
  std::sort(radii.begin(), radii.end());
  // The stiffest oscillation: the lightest pair, or the lightest particle on a wall (m_eff = m). A law
  // whose contact time depends on the radius (Hertz: t_c ~ m*^2/5 R*^-1/5) gets the largest, so the time
  // is a lower bound; one depending on the speed, the bound of the fastest impact (twice that for pairs).
  const double speed = impact_speed_bound();
  const double r_max = radii.back(), r_pair = radii.size() >= 2 ? r_max * radii[radii.size() - 2] / (r_max + radii[radii.size() - 2]) : r_max;
  shortest_contact_time_ = std::numeric_limits<double>::infinity();
  std::visit(
      [&](const auto& laws) {
        if (masses.size() >= 2)
          shortest_contact_time_ = laws.pair.shortest_contact_time(
              {masses[0] * masses[1] / (masses[0] + masses[1]), r_pair, 2 * speed});
        if (!walls_.empty() || masses.size() < 2)
          shortest_contact_time_ =
              std::min(shortest_contact_time_, laws.wall.shortest_contact_time({masses[0], r_max, speed}));
      },
      laws_);
  if (!setup_.dt_s) {
    dt_ = shortest_contact_time_ / setup_.steps_per_contact;
    return;
  }
  dt_ = *setup_.dt_s;
  const double limit = shortest_contact_time_ / setup_.min_steps_per_contact;
  if (!(dt_ > 0) || !std::isfinite(dt_)) throw Error("time step must be > 0, got " + format_double(dt_));
  if (dt_ > limit)
    throw Error("time step " + format_sig(dt_, 4) + " s is too large: the shortest contact lasts " +
                format_sig(shortest_contact_time_, 4) + " s and must span at least " +
                format_sig(setup_.min_steps_per_contact, 3) + " steps (dt <= " + format_sig(limit, 4) +
                " s); velocity Verlet becomes unstable at t_c/1.57 and e is wrong well before");
}

double Simulation::impact_speed_bound() const {
  double fastest = 0;
  for (const Vec3& v : v_) fastest = std::max(fastest, norm(v));
  const double g = norm(setup_.gravity);
  if (!(g > 0)) return fastest;
  const Vec3 extent = setup_.domain.hi - setup_.domain.lo;
  const double height = (std::abs(extent.x * setup_.gravity.x) + std::abs(extent.y * setup_.gravity.y) +
                         std::abs(extent.z * setup_.gravity.z)) / g;
  if (!(height < 1e100)) return std::numeric_limits<double>::infinity();
  return fastest + std::sqrt(2 * g * height);
}

void Simulation::set_external_forces(std::vector<Vec3> forces) {
  if (!forces.empty() && forces.size() != x_.size())
    throw Error("external forces: " + std::to_string(forces.size()) + " given for " + std::to_string(x_.size()) +
                " particles");
  for (size_t i = 0; i < forces.size(); ++i)
    if (!is_finite(forces[i])) throw Error("external force on particle " + std::to_string(id_[i]) + " is not finite");
  // The current force already holds the old external force; swapping it in now makes the next half
  // kick use the new one, exactly as if it had been there at the last force evaluation (like gravity).
  for (size_t i = 0; i < x_.size(); ++i)
    f_[i] += (forces.empty() ? Vec3{} : forces[i]) - (external_.empty() ? Vec3{} : external_[i]);
  external_ = std::move(forces);
}

void Simulation::set_active_threads(int threads) {
  if (team_->set_threads(threads)) partition_threads();
}

void Simulation::step() { run(1); }

void Simulation::run(long steps) {
  while (steps > 0) {
    long done = 0;
    bool ran = false;
    with_law([&](const auto& laws, auto full_step, auto window) {
      ran = in_team([&](int t) {
        const long d = team_steps<decltype(laws.pair), decltype(full_step)::value, decltype(window)::value>(laws, steps);
        if (t == 0) done = d;
      });
    });
    if (!ran) continue;  // the runtime gave fewer threads: run again with those
    steps_ += done;
    steps -= done;
    team_->rethrow_errors();
    if (team_->any_flag(PairTeam::kLeft) || team_->any_flag(PairTeam::kNonFinite)) handle_bad_state();
  }
}

template <typename Work>
bool Simulation::in_team(Work&& work) {
  if (team_->run(std::forward<Work>(work))) return true;
  partition_threads();
  return false;
}

template <class Law, bool kFullStep, bool kWindow>
long Simulation::team_steps(const ContactLawPair<Law>& laws, long steps) {
  const int t = thread_index();
  PairTeam& team = *team_;
  // A step is: own particles (first half kick, drift, own forces), pair forces, own particles (second half
  // kick). The second half kick of one step and the first of the next run in one pass over the particles
  // (the same arithmetic as two passes), except after the last step of the call or a step that raised a flag.
  // Two barriers per step: the flags alternate between two sets (PairTeam::begin_step), so none is needed
  // after the stop flags are read.
  long done = 0;
  team.begin_step(t, steps_ + 1);
  own_particles<Law, kFullStep, kWindow, false>(laws.wall, t);
  while (true) {
    team.barrier();  // every position and every flag is visible to all
    if (team.any_flag(PairTeam::kNonFinite)) break;  // the particle that went non-finite was not advanced
    if (team.any_flag(PairTeam::kRebuild)) rebuild_in_team();
    pair_forces<Law, kFullStep, kWindow>(laws.pair, t);
    team.barrier();
    ++done;
    const bool stop = done == steps || team.any_flag(PairTeam::kLeft) || team.any_flag(PairTeam::kFailed);
    if (stop) {
      finish_kick(t, true);
      break;
    }
    team.begin_step(t, steps_ + done + 1);
    own_particles<Law, kFullStep, kWindow, true>(laws.wall, t);
  }
  // Every thread read the same flags, so all leave together.
  return team.any_flag(PairTeam::kFailed) ? done - 1 : done;  // a failed step is not counted
}

void Simulation::partition_threads() {
  team_->partition(x_.size(), neighbors_.row_start_data(), neighbors_.second_data(), neighbors_.touching_data(),
                   wall_touching_.data());
}

template <class Law, bool kFullStep, bool kWindow, bool kFinishFirst>
void Simulation::own_particles(const Law& wall_law, int thread, bool advance) {
  const size_t begin = team_->own_begin(thread), end = team_->own_begin(thread + 1);
  if constexpr (kFinishFirst) team_->add_spilled_forces(thread, f_.data(), torque_.data());
  const double half_dt = 0.5 * dt_, dt = dt_;
  // Rebuild once any particle may have moved half the skin: two particles approaching each other could
  // then have closed the whole skin. A particle's own wall candidates stay valid until it alone has
  // moved the whole skin (then it tests every wall).
  const double trigger2 = 0.25 * skin_ * skin_, walls_valid2 = skin_ * skin_;
  const std::uint32_t all_walls = walls_.empty() ? 0 : ~std::uint32_t{0} >> (32 - walls_.size());
  const Vec3 g = setup_.gravity;
  const Domain& domain = setup_.domain;
  const bool external = !external_.empty();
  int rebuild = 0, left = 0, non_finite = 0;
  // The wall histories ([particle * walls + wall], mostly idle) are too far apart for the hardware
  // prefetcher: the entries of a particle's candidate walls are fetched a few particles ahead.
  constexpr size_t kAhead = 8;
  const size_t walls = walls_.size();
  for (size_t i = begin; i < end; ++i) {
    if (i + kAhead < end)
      for (std::uint32_t ahead = wall_candidates_[i + kAhead] | wall_touching_[i + kAhead]; ahead; ahead &= ahead - 1) {
        const size_t w = static_cast<size_t>(std::countr_zero(ahead));
        const char* entry = reinterpret_cast<const char*>(&wall_history_[(i + kAhead) * walls + w]);
        __builtin_prefetch(entry, 1);
        __builtin_prefetch(entry + sizeof(ContactHistory) - 1, 1);
      }
    if (advance) {
      const Vec3 dv = f_[i] * (half_dt * inv_mass_[i]), dw = torque_[i] * (half_dt * inv_inertia_[i]);
      if constexpr (kFinishFirst) {  // the previous step's second half kick
        v_[i] += dv;
        w_[i] += dw;
        if (!std::isfinite(norm2(v_[i]) + norm2(w_[i]))) {
          non_finite = 1;  // the run stops; this particle keeps the state that went wrong
          continue;
        }
      }
      v_[i] += dv;
      w_[i] += dw;
      x_[i] += v_[i] * dt;
      if constexpr (kFullStep) {
        v_predicted_[i] = v_[i] + dv;
        w_predicted_[i] = w_[i] + dw;
      }
    }
    // NaN fails every comparison, so this also catches a non-finite position.
    const Vec3& p = x_[i];
    left |= (p.x >= domain.lo.x) & (p.x <= domain.hi.x) & (p.y >= domain.lo.y) & (p.y <= domain.hi.y) &
                    (p.z >= domain.lo.z) & (p.z <= domain.hi.z) ? 0 : 1;
    const double moved2 = norm2(p - x_at_build_[i]);
    rebuild |= moved2 > trigger2 ? 1 : 0;
    Vec3 force = g * mass_[i], torque{};
    if (external) force += external_[i];
    const std::uint32_t candidates = moved2 > walls_valid2 ? all_walls : wall_candidates_[i];
    if ((candidates | wall_touching_[i]) != 0) wall_forces<Law, kFullStep, kWindow>(wall_law, i, candidates, force, torque);
    f_[i] = force;
    torque_[i] = torque;
  }
  team_->flag(thread, PairTeam::kRebuild) = rebuild;
  team_->flag(thread, PairTeam::kLeft) = left;
  if constexpr (kFinishFirst) team_->flag(thread, PairTeam::kNonFinite) = non_finite;
}

void Simulation::rebuild_list(const std::vector<int>* new_to_old) {
  x_at_build_.resize(x_.size());
  wall_candidates_.resize(x_.size());
  while (!in_team([&](int) { rebuild_in_team(new_to_old); })) {
  }
}

void Simulation::rebuild_in_team(const std::vector<int>* new_to_old) {
  const int t = thread_index(), threads = team_->threads();
  neighbors_.build_in_team(x_, radius_, skin_, new_to_old, t, threads, [this] { team_->barrier(); });
  // Wall candidates: like the pair list, walls within radius + skin; until the next rebuild no particle
  // moves more than skin/2, so no other wall can be reached.
  const size_t n = x_.size(), begin = n * t / threads, end = n * (t + 1) / threads;
  const size_t walls = walls_.size();
  for (size_t i = begin; i < end; ++i) {
    x_at_build_[i] = x_[i];
    std::uint32_t mask = 0;
    for (size_t w = 0; w < walls; ++w)
      mask |= dot(x_[i], wall_normal_[w]) - wall_offset_[w] < radius_[i] + skin_ ? std::uint32_t{1} << w : 0;
    wall_candidates_[i] = mask;
  }
  if (t == 0) partition_threads();
  team_->barrier();
}

template <class Law>
void Simulation::start_contact(ContactHistory& h, const ImpactInfo& impact, const Law& law, int thread) {
  double e = 1;
  try {
    e = setup_.restitution->coefficient(impact);
    check_restitution(e, "the restitution model's e");
  } catch (...) {
    team_->keep_current_exception(thread);
    team_->flag(thread, PairTeam::kFailed) = 1;
  }
  h.active = true;
  h.spring = {};
  h.e = e;
  h.impact_speed = impact.normal_speed_mps;
  law.start(h, e, impact.reduced_mass_kg);
}

template <class Law, bool kFullStep, bool kWindow>
void Simulation::wall_forces(const Law& law, size_t i, std::uint32_t candidates, Vec3& force, Vec3& torque) {
  // Most particles touch no wall (the caller skips them): the per-particle bit mask of touching walls
  // spares them any access to the wall contact histories. Only walls listed at the last rebuild (within
  // radius + skin then) can be touched now.
  std::uint32_t& touching = wall_touching_[i];
  const size_t walls = walls_.size();
  const Vec3 position = x_[i];
  const double radius = radius_[i];
  std::uint32_t near = 0;
  for (; candidates; candidates &= candidates - 1) {
    const size_t w = static_cast<size_t>(std::countr_zero(candidates));
    near |= dot(position, wall_normal_[w]) - wall_offset_[w] < radius ? std::uint32_t{1} << w : 0;
  }
  for (std::uint32_t ended = touching & ~near; ended; ended &= ended - 1)
    wall_history_[i * walls + static_cast<size_t>(std::countr_zero(ended))].active = false;
  touching = near;
  for (; near; near &= near - 1) {
    const size_t w = static_cast<size_t>(std::countr_zero(near));
    const Vec3& normal = wall_normal_[w];
    const double distance = dot(position, normal) - wall_offset_[w];
    ContactHistory& h = wall_history_[i * walls + w];
    ContactKinematics k;
    k.normal = normal;
    k.overlap = radius - distance;
    k.m_eff = mass_[i];
    k.lever_i = distance;
    k.lever_j = 0;
    k.r_eff = radius;
    if constexpr (kFullStep)
      set_contact_velocities<true>(k, v_[i], cross(w_[i], normal) * distance, v_predicted_[i],
                                   cross(w_predicted_[i], normal) * distance);
    else
      set_contact_velocities<false>(k, v_[i], cross(w_[i], normal) * distance, {}, {});
    const bool first_step = !h.active;
    if (first_step) {
      ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], walls_[w].material, temperature_[i],
                        temperature_[i], radius, mass_[i], true};
      start_contact(h, impact, law, thread_index());
    }
    Vec3 ft;
    force += law.template force<kWindow>(k, dt_, h, first_step, ft);
    torque -= cross(normal, ft) * k.lever_i;
  }
}

template <class Law, bool kFullStep, bool kWindow>
void Simulation::pair_forces(const Law& law, int thread) {
  const size_t begin = team_->pair_begin(thread), end = team_->pair_begin(thread + 1);
  const size_t* row = neighbors_.row_start_data();
  const int* first = neighbors_.first_data();
  const int* second = neighbors_.second_data();
  ContactHistory* history = neighbors_.history_data();
  std::uint8_t* touching = neighbors_.touching_data();
  Vec3* spill_force = team_->spill_force(thread);
  Vec3* spill_torque = team_->spill_torque(thread);
  // Raw pointers: the arrays' addresses stay in registers instead of being reloaded after every store.
  const Vec3 *x = x_.data(), *v = v_.data(), *w = w_.data();
  const Vec3 *v_damp = v_predicted_.data(), *w_damp = w_predicted_.data();
  const double *radius = radius_.data(), *inv_mass = inv_mass_.data();
  Vec3 *force = f_.data(), *torque = torque_.data();
  const double dt = dt_;
  // The thread's pairs in blocks, each in three passes: (1) which listed pairs touch (no branch on it:
  // which do is unpredictable, and a mispredicted branch per pair cost more than the test), forgetting
  // the contacts that ended; (2) the distances of those in contact, a loop of independent square roots
  // and divisions (vectorised, where one contact's chain of them would stall the whole contact); (3) their
  // forces, in the order of the pairs, so every sum is the one a single pass gives.
  constexpr size_t kBlock = 256;
  std::uint32_t contact[kBlock];
  double distance2[kBlock], distance[kBlock], inv_distance[kBlock];
  size_t i = static_cast<size_t>(-1);  // the row whose force and torque are being summed
  Vec3 force_i{}, torque_i{};
  for (size_t block = row[begin], pairs_end = row[end]; block < pairs_end; block += kBlock) {
    const size_t block_end = std::min(pairs_end, block + kBlock);
    size_t found = 0;
    for (size_t p = block; p < block_end; ++p) {
      const size_t a = static_cast<size_t>(first[p]), b = static_cast<size_t>(second[p]);
      const double radsum = radius[a] + radius[b], r2 = norm2(x[a] - x[b]);
      const std::uint8_t in_contact = r2 < radsum * radsum ? 1 : 0;
      contact[found] = static_cast<std::uint32_t>(p - block);
      distance2[found] = r2;
      found += in_contact;
      touching[p] &= in_contact;
    }
    for (size_t c = 0; c < found; ++c) {
      distance[c] = std::sqrt(distance2[c]);
      inv_distance[c] = 1.0 / distance[c];
    }
    // The histories of the pairs in contact are scattered through the list (most pairs do not touch),
    // too irregularly for the hardware prefetcher: they are fetched a few contacts ahead.
    constexpr size_t kAhead = 6;
    auto prefetch_history = [&](size_t c) {
      const char* entry = reinterpret_cast<const char*>(&history[block + contact[c]]);
      __builtin_prefetch(entry, 1);
      __builtin_prefetch(entry + sizeof(ContactHistory) - 1, 1);
    };
    for (size_t c = 0; c < std::min(found, kAhead); ++c) prefetch_history(c);
    for (size_t c = 0; c < found; ++c) {
      if (c + kAhead < found) prefetch_history(c + kAhead);
      const size_t p = block + contact[c];
      if (static_cast<size_t>(first[p]) != i) {  // the next row: the last one's sum is complete
        if (i != static_cast<size_t>(-1)) {
          force[i] += force_i;
          torque[i] += torque_i;
        }
        force_i = torque_i = Vec3{};
        i = static_cast<size_t>(first[p]);
      }
      const size_t j = static_cast<size_t>(second[p]);
      const double r2 = distance2[c], r = distance[c], inv_r = inv_distance[c];
      const double ri = radius[i], rj = radius[j], radsum = ri + rj;
      ContactHistory& h = history[p];
      ContactKinematics k;
      k.normal = (x[i] - x[j]) * inv_r;
      k.overlap = radsum - r;
      k.lever_i = (r2 + (ri - rj) * radsum) * (0.5 * inv_r);  // (r^2 + r_i^2 - r_j^2) / 2r
      k.lever_j = r - k.lever_i;
      if constexpr (Law::kNeedsEffectiveRadius) k.r_eff = ri * rj / radsum;
      const Vec3 spin = cross(w[i] * k.lever_i + w[j] * k.lever_j, k.normal);
      if constexpr (kFullStep)
        set_contact_velocities<true>(k, v[i] - v[j], spin, v_damp[i] - v_damp[j],
                                     cross(w_damp[i] * k.lever_i + w_damp[j] * k.lever_j, k.normal));
      else
        set_contact_velocities<false>(k, v[i] - v[j], spin, {}, {});
      // The effective mass is needed only by the damping window and by a new contact.
      if constexpr (kWindow) k.m_eff = 1.0 / (inv_mass[i] + inv_mass[j]);
      const bool first_step = !touching[p];
      if (first_step) {
        touching[p] = 1;
        if constexpr (!kWindow) k.m_eff = 1.0 / (inv_mass[i] + inv_mass[j]);
        ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], material_[j], temperature_[i],
                          temperature_[j], ri * rj / radsum, k.m_eff, false};
        start_contact(h, impact, law, thread);
      }
      Vec3 ft;
      const Vec3 f = law.template force<kWindow>(k, dt, h, first_step, ft);
      const Vec3 n_cross_ft = cross(k.normal, ft);
      force_i += f;
      torque_i -= n_cross_ft * k.lever_i;
      // j > i: it is the thread's own particle unless past its range.
      Vec3& force_j = j < end ? force[j] : spill_force[j - end];
      Vec3& torque_j = j < end ? torque[j] : spill_torque[j - end];
      force_j -= f;
      torque_j -= n_cross_ft * k.lever_j;
    }
  }
  if (i != static_cast<size_t>(-1)) {
    force[i] += force_i;
    torque[i] += torque_i;
  }
}

void Simulation::finish_kick(int thread, bool kick) {
  const size_t begin = team_->own_begin(thread), end = team_->own_begin(thread + 1);
  team_->add_spilled_forces(thread, f_.data(), torque_.data());
  const double half_dt = kick ? 0.5 * dt_ : 0.0;
  int non_finite = 0;
  for (size_t i = begin; i < end; ++i) {
    v_[i] += f_[i] * (half_dt * inv_mass_[i]);
    w_[i] += torque_[i] * (half_dt * inv_inertia_[i]);
    non_finite |= std::isfinite(norm2(v_[i]) + norm2(w_[i])) ? 0 : 1;
  }
  team_->flag(thread, PairTeam::kNonFinite) = non_finite;
}

void Simulation::handle_bad_state() {
  const Domain& domain = setup_.domain;
  std::vector<char> leaving(x_.size(), 0);
  for (size_t i = 0; i < x_.size(); ++i) {
    if (!is_finite(x_[i]) || !is_finite(v_[i]) || !is_finite(w_[i]))
      throw Error("non-finite state at step " + std::to_string(steps_) + " (t = " + format_sig(time(), 6) +
                  " s): particle " + std::to_string(id_[i]) + " has position " + vec_text(x_[i]) + ", velocity " +
                  vec_text(v_[i]) + "; the time step or the contact parameters are unstable");
    const Vec3& p = x_[i];
    leaving[i] = p.x < domain.lo.x || p.x > domain.hi.x || p.y < domain.lo.y || p.y > domain.hi.y ||
                 p.z < domain.lo.z || p.z > domain.hi.z;
    if (leaving[i] && setup_.leave == LeavePolicy::error)
      throw Error("particle " + std::to_string(id_[i]) + " left the domain at step " + std::to_string(steps_) +
                  " (t = " + format_sig(time(), 6) + " s) at " + vec_text(p) +
                  " (set the case's on_leave to \"remove\" to remove such particles instead)");
  }
  remove_particles(leaving);
}

void Simulation::remove_particles(const std::vector<char>& leaving) {
  const size_t n = x_.size();
  std::vector<int> new_to_old;
  for (size_t i = 0; i < n; ++i)
    if (!leaving[i]) new_to_old.push_back(static_cast<int>(i));
  auto compact = [&](auto& values) {
    for (size_t k = 0; k < new_to_old.size(); ++k) values[k] = values[new_to_old[k]];
    values.resize(new_to_old.size());
  };
  compact(x_), compact(v_), compact(w_), compact(f_), compact(torque_), compact(v_predicted_), compact(w_predicted_);
  compact(radius_), compact(mass_), compact(inv_mass_), compact(inv_inertia_), compact(temperature_);
  compact(material_), compact(id_);
  if (!external_.empty()) compact(external_);
  std::vector<ContactHistory> walls(walls_.size() * new_to_old.size());
  for (size_t k = 0; k < new_to_old.size(); ++k)
    for (size_t w = 0; w < walls_.size(); ++w) walls[k * walls_.size() + w] = wall_history_[new_to_old[k] * walls_.size() + w];
  wall_history_.swap(walls);
  compact(wall_touching_);
  removed_ += static_cast<long>(n - new_to_old.size());
  rebuild_list(&new_to_old);
}

Energies Simulation::energies() const {
  Energies e;
  for (size_t i = 0; i < x_.size(); ++i) {
    e.translational_J += 0.5 * mass_[i] * norm2(v_[i]);
    e.rotational_J += 0.5 * norm2(w_[i]) / inv_inertia_[i];
    e.gravitational_J -= mass_[i] * dot(setup_.gravity, x_[i]);
  }
  std::visit(
      [&](const auto& laws) {
        for (size_t p = 0; p < neighbors_.size(); ++p) {
          if (!neighbors_.touching(p)) continue;
          const ContactHistory& h = neighbors_.history(p);
          const int i = neighbors_.first(p), j = neighbors_.second(p);
          const double ri = radius_[i], rj = radius_[j];
          e.elastic_J += laws.pair.elastic_energy(std::max(0.0, ri + rj - norm(x_[i] - x_[j])), ri * rj / (ri + rj), h);
        }
        for (size_t w = 0; w < walls_.size(); ++w)
          for (size_t i = 0; i < x_.size(); ++i) {
            const ContactHistory& h = wall_history(w, i);
            if (h.active)
              e.elastic_J += laws.wall.elastic_energy(
                  std::max(0.0, radius_[i] - dot(x_[i] - walls_[w].point, walls_[w].normal)), radius_[i], h);
          }
      },
      laws_);
  return e;
}

size_t Simulation::particle_contacts() const {
  size_t count = 0;
  for (size_t p = 0; p < neighbors_.size(); ++p) count += neighbors_.touching(p) ? 1 : 0;
  return count;
}

size_t Simulation::wall_contacts() const {
  return static_cast<size_t>(std::count_if(wall_history_.begin(), wall_history_.end(),
                                           [](const ContactHistory& h) { return h.active; }));
}

}  // namespace cor::dem

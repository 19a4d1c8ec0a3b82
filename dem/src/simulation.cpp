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
#include "team_barrier.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace cor::dem {

namespace {

constexpr size_t kMinParticlesForThreads = 2000;

int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

std::string vec_text(const Vec3& v) {
  return "(" + format_sig(v.x, 6) + ", " + format_sig(v.y, 6) + ", " + format_sig(v.z, 6) + ")";
}

// Kinematics shared by the normal and tangential parts of one contact (LAMMPS's granular models compute
// these once per pair and hand them to each sub-model).
struct ContactKinematics {
  Vec3 normal;        // unit, from the partner towards particle i
  double overlap;     // delta_n > 0
  double normal_velocity;      // (v_i - v_j) . n, negative while approaching: damping and impact speed
  Vec3 tangential_velocity;    // tangent part of the contact points' relative velocity (Eqs. 38, 42), damping
  Vec3 tangential_displacement_rate;  // the same at the half step: x(n+1) - x(n) over dt, the spring's increment
  double normal_displacement_rate;    // (v_i - v_j) . n at the half step
  double lever_i, lever_j;   // centre-to-contact-plane distances L_i, L_j (Eqs. 39-40)
  double m_eff;
};

inline Vec3 tangent_part(const Vec3& v, const Vec3& n) { return v - n * dot(v, n); }

// Normal + tangential LSD force on particle i (Eqs. 45-56), updating the contact's tangential spring.
// Returns the force on i; the torque on each body is -L n x F_t, computed by the caller.
// The share of a time step that this step's damping force stands for. Velocity Verlet applies a step's
// force over the window [t - dt/2, t + dt/2]; at the ends of a contact the bodies overlap for only part of
// it, and a full-weight damping force there (of order eta v, unlike the spring's k v dt) makes a
// collision's e wrong to first order in dt/t_c (1-3% at t_c/50). So each contact keeps account of the
// time its damping has covered (ContactHistory::damped_until, in steps relative to the current one): the
// first step covers from the onset (extrapolated back from the overlap, including what the previous step
// missed), each step up to its window's end, or up to the separation when the step about to be taken,
// with this step's force, separates the bodies.
inline double damping_window(const ContactKinematics& k, const ContactParameters& p, double dt, bool first_step,
                             ContactHistory& h) {
  const double speed = std::abs(k.normal_velocity);
  const double covered = first_step ? -(speed > 0 ? std::min(k.overlap / (speed * dt), 1.0) : 0.5)
                                    : h.damped_until - 1.0;
  double window_end = 0.5;
  if (k.normal_velocity > 0) {
    // The coming step moves the bodies apart by dt (v(n+1/2) + dt F/m_eff) along n; the separation depends
    // on the window through the force, so a shortened window is computed again with itself (a second pass
    // with the full half step would repeat the first).
    auto end_of_window = [&](double end) {
      const double force = p.kn_N_per_m * k.overlap - std::max(0.0, end - covered) * h.eta_n * k.normal_velocity;
      const double separation = dt * (k.normal_displacement_rate + dt * force / k.m_eff);
      return separation > k.overlap ? k.overlap / separation : 0.5;
    };
    window_end = end_of_window(0.5);
    if (window_end != 0.5) window_end = end_of_window(window_end);
  }
  h.damped_until = window_end;
  return std::max(0.0, window_end - covered);
}

template <bool kWindowDamping>
inline Vec3 lsd_force(const ContactKinematics& k, const ContactParameters& p, double inv_kt, double dt,
                      ContactHistory& h, bool first_step, Vec3& tangential_force) {
  double window = 1.0;
  if constexpr (kWindowDamping) window = damping_window(k, p, dt, first_step, h);
  const double eta_n = h.eta_n * window, eta_t = h.eta_t * window;
  const double fn = p.kn_N_per_m * k.overlap - eta_n * k.normal_velocity;
  // Keep the spring in the current tangent plane (the contact rotates) without changing its length.
  const double spring_length2 = norm2(h.spring);
  if (spring_length2 > 0) {
    h.spring -= k.normal * dot(h.spring, k.normal);
    const double projected2 = norm2(h.spring);
    if (projected2 > 0) h.spring *= std::sqrt(spring_length2 / projected2);
  }
  h.spring += k.tangential_displacement_rate * dt;
  Vec3 ft = -(h.spring * p.kt_N_per_m + k.tangential_velocity * eta_t);
  const double ft2 = norm2(ft);
  const double limit = p.mu * std::abs(fn);
  if (ft2 > limit * limit) {
    // Sliding (Eq. 56): the force is mu |F_n| along the trial force; the spring is shortened to match.
    ft *= limit / std::sqrt(ft2);
    h.spring = -(ft + k.tangential_velocity * eta_t) * inv_kt;
  }
  tangential_force = ft;
  return k.normal * fn + ft;
}

}  // namespace

std::vector<PlaneWall> box_walls(const Vec3& lo, const Vec3& hi, int material, bool open_top) {
  std::vector<PlaneWall> walls{{"x_lo", lo, {1, 0, 0}, material}, {"x_hi", hi, {-1, 0, 0}, material},
                               {"y_lo", lo, {0, 1, 0}, material}, {"y_hi", hi, {0, -1, 0}, material},
                               {"z_lo", lo, {0, 0, 1}, material}};
  if (!open_top) walls.push_back({"z_hi", hi, {0, 0, -1}, material});
  return walls;
}

Simulation::Simulation(SimulationSetup setup) : setup_(std::move(setup)) {
  setup_.contact.validate();
  if (setup_.wall_contact) setup_.wall_contact->validate();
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
  threads_ = x_.size() >= kMinParticlesForThreads || setup_.threads > 0 ? available_threads(setup_.threads) : 1;
  max_threads_ = threads_;
  check_initial_overlaps();
  choose_time_step();
  skin_ = setup_.skin_m.value_or(0.0);
  if (!setup_.skin_m && !radius_.empty()) skin_ = 0.4 * *std::min_element(radius_.begin(), radius_.end());
  if (!(skin_ >= 0) || !std::isfinite(skin_)) throw Error("neighbour skin must be >= 0");
  spill_force_.resize(max_threads_);
  spill_torque_.resize(max_threads_);
  thread_error_.assign(max_threads_, nullptr);
  thread_flags_.assign(static_cast<size_t>(max_threads_ * kFlagStride), 0);
  wall_history_.assign(walls_.size() * x_.size(), ContactHistory{});
  wall_touching_.assign(x_.size(), 0);
  rebuild_list();
  point_damping_velocities();
  // Forces at t = 0, which the first step's half kick needs (serially: it is done once).
  const int threads = threads_;
  threads_ = 1;
  partition_threads();
  if (setup_.damping_at_half_step) own_particles<false, false>(0, false); else own_particles<true, false>(0, false);
  if (setup_.damping_at_half_step) pair_forces<false>(0); else pair_forces<true>(0);
  finish_kick(0, false);
  threads_ = threads;
  partition_threads();
  rethrow_thread_errors();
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
  overlaps.build(x_, radius_, 0.0, threads_);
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
  // The stiffest oscillation: the lightest pair, or the lightest particle on a wall (m_eff = m).
  // Tangential oscillation of a solid sphere: effective mass m_eff / (1 + m R^2 / I) = 2/7 m_eff.
  auto shortest = [](double m_eff, const ContactParameters& c) {
    return std::min(contact_time(m_eff, c.kn_N_per_m), contact_time(2.0 / 7.0 * m_eff, c.kt_N_per_m));
  };
  shortest_contact_time_ = std::numeric_limits<double>::infinity();
  if (masses.size() >= 2)
    shortest_contact_time_ = shortest(masses[0] * masses[1] / (masses[0] + masses[1]), setup_.contact);
  if (!walls_.empty() || masses.size() < 2)
    shortest_contact_time_ = std::min(shortest_contact_time_, shortest(masses[0], wall_contact_parameters()));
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
  const int clamped = std::clamp(threads, 1, max_threads_);
  if (clamped == threads_) return;
  threads_ = clamped;
  partition_threads();
}

void Simulation::point_damping_velocities() {
  damping_v_ = (setup_.damping_at_half_step ? v_ : v_predicted_).data();
  damping_w_ = (setup_.damping_at_half_step ? w_ : w_predicted_).data();
}

void Simulation::step() { run(1); }

void Simulation::run(long steps) {
  while (steps > 0) {
    long done = 0;
    if (!in_team([&](int t) {
          const long d = team_steps(steps);
          if (t == 0) done = d;
        }))
      continue;  // the runtime gave fewer threads: run again with those
    steps_ += done;
    steps -= done;
    rethrow_thread_errors();
    if (any_thread_flag(kLeft) || any_thread_flag(kNonFinite)) handle_bad_state();
  }
}

template <typename Work>
bool Simulation::in_team(Work&& work) {
  if (threads_ == 1) {
    work(0);
    return true;
  }
  // One team for a whole run: a step's only synchronisation is its barriers (a team per step, or per
  // loop, would cost more than a small system's whole step).
  int team = threads_;
  TeamBarrier barrier(threads_);
  barrier_ = &barrier;
#pragma omp parallel num_threads(threads_)
  {
#ifdef _OPENMP
#pragma omp single
    team = omp_get_num_threads();  // the runtime may give fewer threads than asked for
#endif
    if (team == threads_) work(thread_index());
  }
  barrier_ = nullptr;
  if (team == threads_) return true;
  max_threads_ = threads_ = std::max(1, team);
  partition_threads();
  return false;
}

long Simulation::team_steps(long steps) {
  const int t = thread_index();
  const bool predicted = !setup_.damping_at_half_step;
  thread_flag(t, kFailed) = 0;
  thread_flag(t, kNonFinite) = 0;
  // A step is: own particles (first half kick, drift, own forces), pair forces, own particles (second half
  // kick). The second half kick of one step and the first of the next run in one pass over the particles
  // (the same arithmetic as two passes), except after the last step of the call or a step that raised a flag.
  if (predicted) own_particles<true, false>(t); else own_particles<false, false>(t);
  long done = 0;
  while (true) {
    team_barrier();  // every position and every flag is visible to all
    if (any_thread_flag(kNonFinite)) break;  // the particle that went non-finite was not advanced
    if (any_thread_flag(kRebuild)) rebuild_in_team();
    if (predicted) pair_forces<true>(t); else pair_forces<false>(t);
    team_barrier();
    ++done;
    const bool stop = done == steps || any_thread_flag(kLeft) || any_thread_flag(kFailed);
    team_barrier();  // all have read the flags before any thread writes them again
    if (stop) {
      finish_kick(t, true);
      break;
    }
    if (predicted) own_particles<true, true>(t); else own_particles<false, true>(t);
  }
  // Every thread read the same flags, so all leave together.
  return any_thread_flag(kFailed) ? done - 1 : done;  // a failed step is not counted
}

void Simulation::team_barrier() const {
  if (threads_ > 1) barrier_->wait();
}

bool Simulation::any_thread_flag(int which) const {
  for (int t = 0; t < threads_; ++t)
    if (thread_flags_[static_cast<size_t>(t * kFlagStride + which)]) return true;
  return false;
}

void Simulation::partition_threads() {
  const size_t n = x_.size();
  const size_t* row = neighbors_.row_start_data();
  const int* second = neighbors_.second_data();
  const ContactHistory* history = neighbors_.history_data();
  part_.assign(static_cast<size_t>(threads_) + 1, n);
  part_[0] = 0;
  own_part_ = part_;
  spill_end_.assign(static_cast<size_t>(threads_), n);
  if (threads_ == 1 || n == 0) return;
  // Shares of (1) the own-particle pass, where a wall contact costs about five particles' kicks, and (2)
  // the pair rows.
  auto share = [&](std::vector<size_t>& bounds, const std::vector<double>& cumulative) {
    for (int t = 1; t < threads_; ++t) {
      const double target = cumulative[n] * t / threads_;
      bounds[t] = static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin());
      bounds[t] = std::clamp(bounds[t], bounds[t - 1], n);
    }
  };
  constexpr double kWallContactWeight = 5;
  std::vector<double> own_cumulative(n + 1, 0);
  for (size_t i = 0; i < n; ++i)
    own_cumulative[i + 1] = own_cumulative[i] + 1 + kWallContactWeight * std::popcount(wall_touching_[i]);
  share(own_part_, own_cumulative);
  // A row's cost: a little per row, its listed pairs, and about ten times more for those in contact now
  // (they mostly still are until the next rebuild).
  constexpr double kParticleWeight = 1, kContactWeight = 10;
  std::vector<double> cumulative(n + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    double w = kParticleWeight + static_cast<double>(row[i + 1] - row[i]);
    for (size_t p = row[i]; p < row[i + 1]; ++p) w += history[p].active ? kContactWeight : 0;
    cumulative[i + 1] = cumulative[i] + w;
  }
  share(part_, cumulative);
  for (int t = 0; t < threads_; ++t) {
    const size_t end = part_[t + 1];
    size_t reach = end;
    for (size_t i = part_[t]; i < end; ++i)  // rows are sorted: the last pair of a row has its largest j
      if (row[i + 1] > row[i]) reach = std::max(reach, static_cast<size_t>(second[row[i + 1] - 1]) + 1);
    spill_end_[t] = reach;
    // Entries in use are zero (finish_kick clears what it adds), so resizing keeps them zero.
    spill_force_[t].resize(reach - end);
    spill_torque_[t].resize(reach - end);
  }
}

template <bool kPredicted, bool kFinishFirst>
void Simulation::own_particles(int thread, bool advance) {
  const size_t begin = own_begin(thread), end = own_begin(thread + 1);
  if constexpr (kFinishFirst) add_spilled_forces(thread);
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
      if constexpr (kPredicted) {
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
    if ((candidates | wall_touching_[i]) != 0) wall_forces<kPredicted>(i, candidates, force, torque);
    f_[i] = force;
    torque_[i] = torque;
  }
  thread_flag(thread, kRebuild) = rebuild;
  thread_flag(thread, kLeft) = left;
  if constexpr (kFinishFirst) thread_flag(thread, kNonFinite) = non_finite;
}

void Simulation::rebuild_list(const std::vector<int>* new_to_old) {
  x_at_build_.resize(x_.size());
  wall_candidates_.resize(x_.size());
  while (!in_team([&](int) { rebuild_in_team(new_to_old); })) {
  }
}

void Simulation::rebuild_in_team(const std::vector<int>* new_to_old) {
  const int t = thread_index();
  neighbors_.build_in_team(x_, radius_, skin_, new_to_old, t, threads_, [this] { team_barrier(); });
  // Wall candidates: like the pair list, walls within radius + skin; until the next rebuild no particle
  // moves more than skin/2, so no other wall can be reached.
  const size_t n = x_.size(), begin = n * t / threads_, end = n * (t + 1) / threads_;
  const size_t walls = walls_.size();
  for (size_t i = begin; i < end; ++i) {
    x_at_build_[i] = x_[i];
    std::uint32_t mask = 0;
    for (size_t w = 0; w < walls; ++w)
      mask |= dot(x_[i], wall_normal_[w]) - wall_offset_[w] < radius_[i] + skin_ ? std::uint32_t{1} << w : 0;
    wall_candidates_[i] = mask;
  }
  if (t == 0) partition_threads();
  team_barrier();
}

void Simulation::start_contact(ContactHistory& h, const ImpactInfo& impact, const ContactParameters& p, int thread) {
  double e = 1;
  try {
    e = setup_.restitution->coefficient(impact);
    check_restitution(e, "the restitution model's e");
  } catch (...) {
    // Exceptions must not cross the parallel region: kept and rethrown by the calling thread after it.
    if (!thread_error_[thread]) thread_error_[thread] = std::current_exception();
    thread_flag(thread, kFailed) = 1;
  }
  h.active = true;
  h.spring = {};
  h.e = e;
  h.impact_speed = impact.normal_speed_mps;
  h.eta_n = damping_from_restitution(e, impact.reduced_mass_kg, p.kn_N_per_m);
  h.eta_t = p.e_t ? damping_from_restitution(*p.e_t, impact.reduced_mass_kg, p.kt_N_per_m)
                  : p.eta_t_over_eta_n * h.eta_n;
}

template <bool kPredicted>
void Simulation::wall_forces(size_t i, std::uint32_t candidates, Vec3& force, Vec3& torque) {
  // Most particles touch no wall (the caller skips them): the per-particle bit mask of touching walls
  // spares them any access to the wall contact histories. Only walls listed at the last rebuild (within
  // radius + skin then) can be touched now.
  std::uint32_t& touching = wall_touching_[i];
  const ContactParameters& params = wall_contact_parameters();
  const double inv_kt = 1.0 / params.kt_N_per_m;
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
    k.normal_displacement_rate = dot(v_[i], normal);
    k.tangential_displacement_rate = tangent_part(v_[i] - cross(w_[i], normal) * distance, normal);
    if constexpr (kPredicted) {
      k.normal_velocity = dot(v_predicted_[i], normal);
      k.tangential_velocity = tangent_part(v_predicted_[i] - cross(w_predicted_[i], normal) * distance, normal);
    } else {
      k.normal_velocity = k.normal_displacement_rate;
      k.tangential_velocity = k.tangential_displacement_rate;
    }
    const bool first_step = !h.active;
    if (first_step) {
      ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], walls_[w].material, temperature_[i],
                        temperature_[i], radius, mass_[i], true};
      start_contact(h, impact, params, thread_index());
    }
    Vec3 ft;
    force += lsd_force<kPredicted>(k, params, inv_kt, dt_, h, first_step, ft);
    torque -= cross(normal, ft) * k.lever_i;
  }
}

template <bool kPredicted>
void Simulation::pair_forces(int thread) {
  const size_t begin = part_[thread], end = part_[thread + 1];
  const size_t* row = neighbors_.row_start_data();
  const int* second = neighbors_.second_data();
  ContactHistory* history = neighbors_.history_data();
  Vec3* spill_force = spill_force_[thread].data();
  Vec3* spill_torque = spill_torque_[thread].data();
  // Raw pointers: the arrays' addresses stay in registers instead of being reloaded after every store.
  const Vec3 *x = x_.data(), *v = v_.data(), *w = w_.data();
  const Vec3 *v_damp = v_predicted_.data(), *w_damp = w_predicted_.data();
  const double *radius = radius_.data(), *inv_mass = inv_mass_.data();
  Vec3 *force = f_.data(), *torque = torque_.data();
  const ContactParameters& params = setup_.contact;
  const double inv_kt = 1.0 / params.kt_N_per_m;
  const double dt = dt_;
  for (size_t i = begin; i < end; ++i) {
    const size_t p_end = row[i + 1];
    size_t p = row[i];
    if (p == p_end) continue;
    const Vec3 xi = x[i], vi = v[i], wi = w[i];
    const double ri = radius[i], inv_mass_i = inv_mass[i];
    Vec3 force_i{}, torque_i{};
    for (; p < p_end; ++p) {
      const size_t j = static_cast<size_t>(second[p]);
      const Vec3 d = xi - x[j];
      const double r2 = norm2(d);
      const double rj = radius[j], radsum = ri + rj;
      ContactHistory& h = history[p];
      if (r2 >= radsum * radsum) {
        if (h.active) h.active = false;  // written only on change: most listed pairs never touch
        continue;
      }
      const double r = std::sqrt(r2), inv_r = 1.0 / r;
      ContactKinematics k;
      k.normal = d * inv_r;
      k.overlap = radsum - r;
      k.lever_i = (r2 + (ri - rj) * radsum) * (0.5 * inv_r);  // (r^2 + r_i^2 - r_j^2) / 2r
      k.lever_j = r - k.lever_i;
      const Vec3 relative = vi - v[j];
      k.normal_displacement_rate = dot(relative, k.normal);
      k.tangential_displacement_rate =
          tangent_part(relative - cross(wi * k.lever_i + w[j] * k.lever_j, k.normal), k.normal);
      if constexpr (kPredicted) {
        const Vec3 damped = v_damp[i] - v_damp[j];
        k.normal_velocity = dot(damped, k.normal);
        k.tangential_velocity =
            tangent_part(damped - cross(w_damp[i] * k.lever_i + w_damp[j] * k.lever_j, k.normal), k.normal);
      } else {
        k.normal_velocity = k.normal_displacement_rate;
        k.tangential_velocity = k.tangential_displacement_rate;
      }
      // The effective mass is needed only by the damping window and by a new contact.
      if (kPredicted) k.m_eff = 1.0 / (inv_mass_i + inv_mass[j]);
      const bool first_step = !h.active;
      if (first_step) {
        if (!kPredicted) k.m_eff = 1.0 / (inv_mass_i + inv_mass[j]);
        ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], material_[j], temperature_[i],
                          temperature_[j], ri * rj / radsum, k.m_eff, false};
        start_contact(h, impact, params, thread);
      }
      Vec3 ft;
      const Vec3 f = lsd_force<kPredicted>(k, params, inv_kt, dt, h, first_step, ft);
      const Vec3 n_cross_ft = cross(k.normal, ft);
      force_i += f;
      torque_i -= n_cross_ft * k.lever_i;
      // j > i: it is the thread's own particle unless past its range.
      Vec3& force_j = j < end ? force[j] : spill_force[j - end];
      Vec3& torque_j = j < end ? torque[j] : spill_torque[j - end];
      force_j -= f;
      torque_j -= n_cross_ft * k.lever_j;
    }
    force[i] += force_i;
    torque[i] += torque_i;
  }
}

void Simulation::add_spilled_forces(int thread) {
  // The pair forces the threads put past their pair ranges, on this thread's own particles.
  const size_t begin = own_begin(thread), end = own_begin(thread + 1);
  for (int u = 0; u < threads_; ++u) {
    const size_t base = part_[u + 1], lo = std::max(begin, base), hi = std::min(end, spill_end_[u]);
    Vec3* spill_force = spill_force_[u].data();
    Vec3* spill_torque = spill_torque_[u].data();
    for (size_t k = lo; k < hi; ++k) {
      f_[k] += spill_force[k - base];
      torque_[k] += spill_torque[k - base];
      spill_force[k - base] = spill_torque[k - base] = Vec3{};
    }
  }
}

void Simulation::finish_kick(int thread, bool kick) {
  const size_t begin = own_begin(thread), end = own_begin(thread + 1);
  add_spilled_forces(thread);
  const double half_dt = kick ? 0.5 * dt_ : 0.0;
  int non_finite = 0;
  for (size_t i = begin; i < end; ++i) {
    v_[i] += f_[i] * (half_dt * inv_mass_[i]);
    w_[i] += torque_[i] * (half_dt * inv_inertia_[i]);
    non_finite |= std::isfinite(norm2(v_[i]) + norm2(w_[i])) ? 0 : 1;
  }
  thread_flag(thread, kNonFinite) = non_finite;
}

void Simulation::rethrow_thread_errors() {
  for (std::exception_ptr& error : thread_error_)
    if (error) {
      std::exception_ptr first = error;
      std::fill(thread_error_.begin(), thread_error_.end(), nullptr);
      std::rethrow_exception(first);
    }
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
  point_damping_velocities();
  rebuild_list(&new_to_old);
}

Energies Simulation::energies() const {
  Energies e;
  for (size_t i = 0; i < x_.size(); ++i) {
    e.translational_J += 0.5 * mass_[i] * norm2(v_[i]);
    e.rotational_J += 0.5 * norm2(w_[i]) / inv_inertia_[i];
    e.gravitational_J -= mass_[i] * dot(setup_.gravity, x_[i]);
  }
  auto spring_energy = [](const ContactParameters& c, const ContactHistory& h, double overlap) {
    return 0.5 * c.kn_N_per_m * overlap * overlap + 0.5 * c.kt_N_per_m * norm2(h.spring);
  };
  for (size_t p = 0; p < neighbors_.size(); ++p) {
    const ContactHistory& h = neighbors_.history(p);
    if (!h.active) continue;
    const int i = neighbors_.first(p), j = neighbors_.second(p);
    e.elastic_J += spring_energy(setup_.contact, h, std::max(0.0, radius_[i] + radius_[j] - norm(x_[i] - x_[j])));
  }
  for (size_t w = 0; w < walls_.size(); ++w)
    for (size_t i = 0; i < x_.size(); ++i) {
      const ContactHistory& h = wall_history(w, i);
      if (h.active)
        e.elastic_J += spring_energy(wall_contact_parameters(), h,
                                     std::max(0.0, radius_[i] - dot(x_[i] - walls_[w].point, walls_[w].normal)));
    }
  return e;
}

size_t Simulation::particle_contacts() const {
  size_t count = 0;
  for (size_t p = 0; p < neighbors_.size(); ++p) count += neighbors_.history(p).active ? 1 : 0;
  return count;
}

size_t Simulation::wall_contacts() const {
  return static_cast<size_t>(std::count_if(wall_history_.begin(), wall_history_.end(),
                                           [](const ContactHistory& h) { return h.active; }));
}

}  // namespace cor::dem

#include "cor/dem/simulation.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"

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

int available_threads(int requested) {
  if (requested > 0) return requested;
#ifdef _OPENMP
  return std::max(1, omp_get_max_threads());
#else
  return 1;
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
    for (int pass = 0; pass < 2; ++pass) {  // the separation depends on the window through the force
      const double force = p.kn_N_per_m * k.overlap - std::max(0.0, window_end - covered) * h.eta_n * k.normal_velocity;
      // The coming step moves the bodies apart by dt (v(n+1/2) + dt F/m_eff) along n.
      const double separation = dt * (k.normal_displacement_rate + dt * force / k.m_eff);
      window_end = separation > k.overlap ? k.overlap / separation : 0.5;
    }
  }
  h.damped_until = window_end;
  return std::max(0.0, window_end - covered);
}

inline Vec3 lsd_force(const ContactKinematics& k, const ContactParameters& p, double dt, ContactHistory& h,
                      bool first_step, bool window_damping, Vec3& tangential_force) {
  const double window = window_damping ? damping_window(k, p, dt, first_step, h) : 1.0;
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
    h.spring = -(ft + k.tangential_velocity * eta_t) * (1.0 / p.kt_N_per_m);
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
  thread_force_.assign(max_threads_, std::vector<Vec3>(x_.size()));
  thread_torque_.assign(max_threads_, std::vector<Vec3>(x_.size()));
  thread_error_.assign(max_threads_, nullptr);
  wall_history_.assign(walls_.size() * x_.size(), ContactHistory{});
  wall_touching_.assign(x_.size(), 0);
  rebuild_list();
  thread_flags_.assign(static_cast<size_t>(max_threads_ * kFlagStride), 0);
  point_damping_velocities();
  // Forces at t = 0, which the first step's half kick needs.
  if (threads_ > 1) {
#pragma omp parallel num_threads(threads_)
    compute_forces_and_finish_kick(false);
  } else {
    compute_forces_and_finish_kick(false);
  }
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
  double m_eff = masses.size() >= 2 ? masses[0] * masses[1] / (masses[0] + masses[1]) : masses[0];
  if (walls_.empty() && masses.size() < 2) m_eff = masses[0];
  const ContactParameters& c = setup_.contact;
  // Tangential oscillation of a solid sphere: effective mass m_eff / (1 + m R^2 / I) = 2/7 m_eff.
  const double normal_tc = contact_time(m_eff, c.kn_N_per_m);
  const double tangential_tc = contact_time(2.0 / 7.0 * m_eff, c.kt_N_per_m);
  shortest_contact_time_ = std::min(normal_tc, tangential_tc);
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
  threads_ = std::clamp(threads, 1, max_threads_);
}

void Simulation::point_damping_velocities() {
  damping_v_ = (setup_.damping_at_half_step ? v_ : v_predicted_).data();
  damping_w_ = (setup_.damping_at_half_step ? w_ : w_predicted_).data();
}

void Simulation::run(long steps) {
  for (long s = 0; s < steps; ++s) step();
}

void Simulation::step() {
  // One parallel region per step: its few barriers are the only synchronisation (thread start-up and
  // joins per loop would cost more than a small system's whole step).
  if (threads_ > 1) {
#pragma omp parallel num_threads(threads_)
    step_in_team();
  } else {
    step_in_team();
  }
  rethrow_thread_errors();
  ++steps_;
  if (any_thread_flag(kSuspicious)) handle_bad_state();
}

void Simulation::step_in_team() {
  first_half_kick_and_drift();  // ends with a barrier: every thread sees every flag
  if (any_thread_flag(kRebuild)) rebuild_in_team();
  compute_forces_and_finish_kick(true);
}

bool Simulation::any_thread_flag(int which) const {
  for (int t = 0; t < threads_; ++t)
    if (thread_flags_[static_cast<size_t>(t * kFlagStride + which)]) return true;
  return false;
}

int& Simulation::thread_flag(int which) {
  return thread_flags_[static_cast<size_t>(thread_index() * kFlagStride + which)];
}

void Simulation::first_half_kick_and_drift() {
  const long n = static_cast<long>(x_.size());
  const double half_dt = 0.5 * dt_, dt = dt_;
  const bool predict = !setup_.damping_at_half_step;
  // Rebuild once any particle may have moved half the skin: two particles approaching each other could
  // then have closed the whole skin.
  const double trigger2 = 0.25 * skin_ * skin_;
  int& rebuild = thread_flag(kRebuild);
  rebuild = 0;
#pragma omp for schedule(static)
  for (long i = 0; i < n; ++i) {
    const Vec3 dv = f_[i] * (half_dt * inv_mass_[i]), dw = torque_[i] * (half_dt * inv_inertia_[i]);
    v_[i] += dv;
    w_[i] += dw;
    x_[i] += v_[i] * dt;
    if (predict) {
      v_predicted_[i] = v_[i] + dv;
      w_predicted_[i] = w_[i] + dw;
    }
    rebuild |= norm2(x_[i] - x_at_build_[i]) > trigger2 ? 1 : 0;
  }
}

void Simulation::rebuild_list(const std::vector<int>* new_to_old) {
  x_at_build_.resize(x_.size());
  wall_candidates_.resize(x_.size());
  if (threads_ > 1) {
#pragma omp parallel num_threads(threads_)
    rebuild_in_team(new_to_old);
  } else {
    rebuild_in_team(new_to_old);
  }
}

void Simulation::rebuild_in_team(const std::vector<int>* new_to_old) {
  neighbors_.build_in_team(x_, radius_, skin_, new_to_old);
  // Wall candidates: like the pair list, walls within radius + skin; until the next rebuild no particle
  // moves more than skin/2, so no other wall can be reached.
  const long n = static_cast<long>(x_.size());
  const size_t walls = walls_.size();
#pragma omp for schedule(static)
  for (long i = 0; i < n; ++i) {
    x_at_build_[i] = x_[i];
    std::uint32_t mask = 0;
    for (size_t w = 0; w < walls; ++w)
      mask |= dot(x_[i], wall_normal_[w]) - wall_offset_[w] < radius_[i] + skin_ ? std::uint32_t{1} << w : 0;
    wall_candidates_[i] = mask;
  }
}

void Simulation::start_contact(ContactHistory& h, const ImpactInfo& impact, int thread) {
  double e = 1;
  try {
    e = setup_.restitution->coefficient(impact);
    check_restitution(e, "the restitution model's e");
  } catch (...) {
    // Exceptions must not cross the parallel region: kept and rethrown by the calling thread after it.
    if (!thread_error_[thread]) thread_error_[thread] = std::current_exception();
  }
  const ContactParameters& p = setup_.contact;
  h.active = true;
  h.spring = {};
  h.e = e;
  h.impact_speed = impact.normal_speed_mps;
  h.eta_n = damping_from_restitution(e, impact.reduced_mass_kg, p.kn_N_per_m);
  h.eta_t = p.e_t ? damping_from_restitution(*p.e_t, impact.reduced_mass_kg, p.kt_N_per_m)
                  : p.eta_t_over_eta_n * h.eta_n;
}

void Simulation::apply_wall_forces(size_t i, Vec3& force, Vec3& torque) {
  // Most particles touch no wall: the per-particle bit mask of touching walls spares them any access to
  // the wall contact histories.
  // Only walls listed at the last rebuild (within radius + skin then) can be touched now.
  std::uint32_t candidates = wall_candidates_[i];
  std::uint32_t& touching = wall_touching_[i];
  if ((candidates | touching) == 0) return;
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
    const PlaneWall& wall = walls_[w];
    const double distance = dot(position, wall_normal_[w]) - wall_offset_[w];
    ContactHistory& h = wall_history_[i * walls_.size() + w];
    ContactKinematics k;
    k.normal = wall.normal;
    k.overlap = radius_[i] - distance;
    k.m_eff = mass_[i];
    k.lever_i = distance;
    k.lever_j = 0;
    const Vec3& vd = damping_v_[i];
    k.normal_velocity = dot(vd, k.normal);
    k.tangential_velocity = tangent_part(vd - cross(damping_w_[i], k.normal) * distance, k.normal);
    k.tangential_displacement_rate = tangent_part(v_[i] - cross(w_[i], k.normal) * distance, k.normal);
    k.normal_displacement_rate = dot(v_[i], k.normal);
    const bool first_step = !h.active;
    if (first_step) {
      ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], wall.material, temperature_[i],
                        temperature_[i], radius_[i], mass_[i], true};
      start_contact(h, impact, thread_index());
    }
    Vec3 ft;
    force += lsd_force(k, setup_.contact, dt_, h, first_step, !setup_.damping_at_half_step, ft);
    torque -= cross(k.normal, ft) * k.lever_i;
  }
}

void Simulation::apply_pair_forces(int thread, Vec3* force, Vec3* torque) {
  const long pairs = static_cast<long>(neighbors_.size());
  const int* first = neighbors_.first_data();
  const int* second = neighbors_.second_data();
  ContactHistory* history = neighbors_.history_data();
  // Contacts cluster (the bed at the bottom holds nearly all of them, the listed pairs above are mostly
  // apart), so equal static shares would leave one thread waiting: chunks are handed out dynamically,
  // which the per-thread force buffers allow.
#pragma omp for schedule(dynamic, 512) nowait
  for (long p = 0; p < pairs; ++p) {
    const int i = first[p], j = second[p];
    const Vec3 d = x_[i] - x_[j];
    const double r2 = norm2(d);
    const double radsum = radius_[i] + radius_[j];
    ContactHistory& h = history[p];
    if (r2 >= radsum * radsum) {
      if (h.active) h.active = false;  // written only on change: most listed pairs never touch
      continue;
    }
    const double r = std::sqrt(r2);
    ContactKinematics k;
    k.normal = d * (1.0 / r);
    k.overlap = radsum - r;
    k.lever_i = (r2 + radius_[i] * radius_[i] - radius_[j] * radius_[j]) / (2 * r);
    k.lever_j = r - k.lever_i;
    const Vec3 relative = damping_v_[i] - damping_v_[j];
    k.normal_velocity = dot(relative, k.normal);
    k.tangential_velocity =
        tangent_part(relative - cross(damping_w_[i] * k.lever_i + damping_w_[j] * k.lever_j, k.normal), k.normal);
    const Vec3 half_step_relative = v_[i] - v_[j];
    k.normal_displacement_rate = dot(half_step_relative, k.normal);
    k.tangential_displacement_rate = tangent_part(
        half_step_relative - cross(w_[i] * k.lever_i + w_[j] * k.lever_j, k.normal), k.normal);
    k.m_eff = 1.0 / (inv_mass_[i] + inv_mass_[j]);
    const bool first_step = !h.active;
    if (first_step) {
      ImpactInfo impact{std::max(0.0, -k.normal_velocity), material_[i], material_[j], temperature_[i],
                        temperature_[j], radius_[i] * radius_[j] / radsum, k.m_eff, false};
      start_contact(h, impact, thread);
    }
    Vec3 ft;
    const Vec3 f = lsd_force(k, setup_.contact, dt_, h, first_step, !setup_.damping_at_half_step, ft);
    const Vec3 n_cross_ft = cross(k.normal, ft);
    force[i] += f;
    force[j] -= f;
    torque[i] -= n_cross_ft * k.lever_i;
    torque[j] -= n_cross_ft * k.lever_j;
  }
}

void Simulation::compute_forces_and_finish_kick(bool kick) {
  const long n = static_cast<long>(x_.size());
  const Domain& domain = setup_.domain;
  const double half_dt = kick ? 0.5 * dt_ : 0.0;
  const Vec3 g = setup_.gravity;
  {
    const int t = thread_index();
    int& suspicious = thread_flag(kSuspicious);
    suspicious = 0;
    Vec3* force = t == 0 ? f_.data() : thread_force_[t].data();
    Vec3* torque = t == 0 ? torque_.data() : thread_torque_[t].data();
#pragma omp for schedule(static)
    for (long i = 0; i < n; ++i) {
      f_[i] = g * mass_[i];
      if (!external_.empty()) f_[i] += external_[i];
      torque_[i] = {};
      apply_wall_forces(static_cast<size_t>(i), f_[i], torque_[i]);
      for (int k = 1; k < threads_; ++k) thread_force_[k][i] = thread_torque_[k][i] = Vec3{};
    }
    apply_pair_forces(t, force, torque);
#pragma omp barrier
#pragma omp for schedule(static)
    for (long i = 0; i < n; ++i) {
      for (int k = 1; k < threads_; ++k) {
        f_[i] += thread_force_[k][i];
        torque_[i] += thread_torque_[k][i];
      }
      v_[i] += f_[i] * (half_dt * inv_mass_[i]);
      w_[i] += torque_[i] * (half_dt * inv_inertia_[i]);
      // NaN fails every comparison, so one test covers both a non-finite state and leaving the domain.
      const Vec3& p = x_[i];
      const bool inside = p.x >= domain.lo.x && p.x <= domain.hi.x && p.y >= domain.lo.y && p.y <= domain.hi.y &&
                          p.z >= domain.lo.z && p.z <= domain.hi.z;
      suspicious |= inside && std::isfinite(norm2(v_[i]) + norm2(w_[i])) ? 0 : 1;
    }
  }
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
  for (auto& buffer : thread_force_) buffer.resize(new_to_old.size());
  for (auto& buffer : thread_torque_) buffer.resize(new_to_old.size());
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
  const ContactParameters& c = setup_.contact;
  auto spring_energy = [&](const ContactHistory& h, double overlap) {
    return 0.5 * c.kn_N_per_m * overlap * overlap + 0.5 * c.kt_N_per_m * norm2(h.spring);
  };
  for (size_t p = 0; p < neighbors_.size(); ++p) {
    const ContactHistory& h = neighbors_.history(p);
    if (!h.active) continue;
    const int i = neighbors_.first(p), j = neighbors_.second(p);
    e.elastic_J += spring_energy(h, std::max(0.0, radius_[i] + radius_[j] - norm(x_[i] - x_[j])));
  }
  for (size_t w = 0; w < walls_.size(); ++w)
    for (size_t i = 0; i < x_.size(); ++i) {
      const ContactHistory& h = wall_history(w, i);
      if (h.active) e.elastic_J += spring_energy(h, std::max(0.0, radius_[i] - dot(x_[i] - walls_[w].point, walls_[w].normal)));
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

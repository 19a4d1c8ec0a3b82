#pragma once
// The linear spring-dashpot contact of the thesis (Section 2.2, Eqs. 36-56): parameters validated in one
// place, the damping that makes a binary collision return a given e (Eq. 48/53), the contact time, and the
// per-contact history that lives only while the contact lasts.
#include <optional>

#include "cor/dem/vec3.hpp"

namespace cor::dem {

struct ContactParameters {
  double kn_N_per_m = 0;  // normal stiffness k_n (Eq. 46)
  double kt_N_per_m = 0;  // tangential stiffness k_t (Eq. 51)
  double mu = 0;          // Coulomb friction coefficient (Eq. 56)
  // Tangential damping: from a tangential restitution e_t through Eq. 53 when given, otherwise as a fixed
  // fraction of the contact's normal damping (LAMMPS/LIGGGHTS use gamma_t = gamma_n / 2 by default, which
  // the peer benchmark needs).
  std::optional<double> e_t;
  double eta_t_over_eta_n = 0.5;

  // Throws cor::Error naming the offending parameter.
  void validate() const;
};

// Eq. 48 / Eq. 53: eta = 2 |ln e| sqrt(m_eff k) / sqrt(pi^2 + ln^2 e). e must lie in (0, 1].
double damping_from_restitution(double e, double m_eff_kg, double k_N_per_m);
// The inverse: the e that a binary LSD collision with this damping returns (underdamped only).
double restitution_from_damping(double eta, double m_eff_kg, double k_N_per_m);
// t_c = pi / sqrt(k/m_eff - (eta / 2 m_eff)^2), the duration of a binary LSD contact.
double contact_time(double m_eff_kg, double k_N_per_m, double eta = 0);

// Throws cor::Error unless 0 < e <= 1 (and finite); `what` names the value in the message.
void check_restitution(double e, const char* what);

// History of one contact, created at first overlap and dropped when the contact ends. e and the damping
// are fixed from the normal relative speed at first overlap (the dynamic restitution) and kept.
struct ContactHistory {
  Vec3 spring;          // tangential spring elongation delta_t (Eqs. 54-55), kept in the tangent plane
  double e = 1;         // restitution fixed at first overlap
  double eta_n = 0;     // normal damping from e (Eq. 48)
  double eta_t = 0;     // tangential damping (Eq. 53 or the fixed fraction)
  double impact_speed = 0;  // normal approach speed at first overlap, m/s
  double damped_until = 0;  // end of the time the damping has covered, in steps after the current one
  bool active = false;
};

}  // namespace cor::dem

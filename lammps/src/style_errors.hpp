#pragma once
// A first overlap's e and damping, with a failure of the law (bad input at run time) as a LAMMPS error of the
// rank that met it, naming the style.
#include <exception>
#include <string>

#include "error.h"
#include "law_settings.hpp"

namespace cor::lammps {

inline ContactDamping damping_or_error(LAMMPS_NS::Error* error, const char* style, const dem::RestitutionModel& model,
                                       const dem::ImpactInfo& impact, double kn_N_per_m) {
  try {
    return contact_damping(model, impact, kn_N_per_m);
  } catch (const std::exception& ex) {
    error->one(FLERR, std::string(style) + ": " + ex.what());
  }
  return {};
}

}  // namespace cor::lammps

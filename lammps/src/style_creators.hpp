#pragma once
// The creators of the cor styles, shared by the registration in a linked LAMMPS (register.cpp) and the
// plugin (plugin.cpp).
namespace LAMMPS_NS {
class LAMMPS;
class Pair;
class Fix;
class Command;
}  // namespace LAMMPS_NS

namespace cor::lammps {
LAMMPS_NS::Pair* create_pair(LAMMPS_NS::LAMMPS* lmp);
LAMMPS_NS::Fix* create_wall(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg);
LAMMPS_NS::Command* create_summary(LAMMPS_NS::LAMMPS* lmp);
}  // namespace cor::lammps

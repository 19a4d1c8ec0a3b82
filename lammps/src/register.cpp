#include "cor/lammps/styles.hpp"

#include "cor_summary.hpp"
#include "fix_wall_gran_cor.hpp"
#include "force.h"
#include "input.h"
#include "lammps.h"
#include "modify.h"
#include "pair_gran_cor.hpp"
#include "style_creators.hpp"

namespace cor::lammps {

LAMMPS_NS::Pair* create_pair(LAMMPS_NS::LAMMPS* lmp) { return new PairGranCor(lmp); }
LAMMPS_NS::Fix* create_wall(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) { return new FixWallGranCor(lmp, narg, arg); }
LAMMPS_NS::Command* create_summary(LAMMPS_NS::LAMMPS* lmp) { return new CorSummary(lmp); }

void register_styles(LAMMPS_NS::LAMMPS* lmp) {
  (*lmp->force->pair_map)["gran/cor"] = &create_pair;
  (*lmp->modify->fix_map)["wall/gran/cor"] = &create_wall;
  (*lmp->input->command_map)["cor_summary"] = &create_summary;
}

}  // namespace cor::lammps

#pragma once
// cor_summary SUMMARY.json [contacts CONTACTS.csv]: after a run, writes (rank 0, whole or not at all) the keys
// of `cor dem run --summary` (particles, steps, wall_s, particle_steps_per_s, final_mean_z_m, final_max_z_m)
// and the first-overlap e of every contact the cor styles saw (count, mean, histogram; all of them, one row
// each, in CONTACTS.csv).
#include "command.h"

namespace cor::lammps {

class CorSummary : public LAMMPS_NS::Command {
 public:
  explicit CorSummary(LAMMPS_NS::LAMMPS* lmp) : Command(lmp) {}
  void command(int narg, char** arg) override;
};

}  // namespace cor::lammps

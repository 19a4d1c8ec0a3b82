#pragma once
// The cor styles for LAMMPS (docs/lammps.md): pair_style gran/cor, fix wall/gran/cor (plane walls) and the
// command cor_summary (summary.json and the per-contact record of the first-overlap e).
namespace LAMMPS_NS {
class LAMMPS;
}

namespace cor::lammps {

// Makes the styles available to the input decks of this LAMMPS instance (before it reads its input).
void register_styles(LAMMPS_NS::LAMMPS* lmp);

}  // namespace cor::lammps

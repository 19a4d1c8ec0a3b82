#pragma once
// fix wall/gran/cor: plane walls (xplane, yplane, zplane) with the linear spring-dashpot contact of
// LAMMPS's wall/gran hooke/history and the normal damping of each contact from a restitution e fixed at
// first overlap, from the cor restitution law of pair gran/cor (which must be the pair style: the wall
// takes its restitution settings and type materials from it) with the wall's own material:
//   fix ID GROUP wall/gran/cor KN KT MU material NAME xplane|yplane|zplane LO HI [tangential_damping R]
// The per-atom history is [shear x3, gamma_n, e]; it moves with the atom between sub-domains.
#include <memory>
#include <string>
#include <vector>

#include "fix_wall_gran.h"
#include "law_settings.hpp"

namespace cor::lammps {

class PairGranCor;

// The base class's arguments, built before it is (base-from-member): `wall/gran hooke/history KN KT 0 0 MU 1
// WALLSTYLE LO HI`; it parses the wall geometry and keeps the per-atom history and its migration.
struct WallArguments {
  WallArguments(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg);
  std::vector<std::string> words;
  std::vector<char*> argv;
  std::string material;
  double tangential_ratio = -1;  // < 0: the pair style's
  int argc() const { return static_cast<int>(argv.size()); }
};

class FixWallGranCor : private WallArguments, public LAMMPS_NS::FixWallGran {
 public:
  static constexpr int kGamma = 3, kE = 4, kHistory = 5;

  FixWallGranCor(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg);
  void init() override;
  void post_force(int vflag) override;
  void post_force_respa(int, int, int) override;

  const std::string& wall_material() const { return material; }
  std::vector<ContactRecord>& records() { return records_; }

 private:
  PairGranCor* pair_ = nullptr;
  std::shared_ptr<const dem::RestitutionModel> model_;
  std::vector<ContactRecord> records_;
  bool record_ = true;
};

}  // namespace cor::lammps

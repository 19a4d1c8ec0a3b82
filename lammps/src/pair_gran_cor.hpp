#pragma once
// pair_style gran/cor: LAMMPS's linear spring-dashpot granular pair (normal and tangential springs,
// tangential history, Coulomb friction) with the normal damping of each contact set from a restitution
// e fixed at first overlap: the cor restitution law at the contact's own normal impact speed, the pair's
// E* (atom type -> material, from pair_coeff) and temperature (per type or per atom). Syntax in
// docs/lammps.md:
//   pair_style gran/cor KN KT MU [restitution constant E | table FILE|default | thornton] [keyword value ...]
//   pair_coeff * * MATERIAL_OF_TYPE_1 ... MATERIAL_OF_TYPE_N [temperature T1 ... TN]
// Built on LAMMPS's gran/hooke/history (its neighbour lists, history fix, cut-offs and restart layout);
// the history per contact is [shear x3, gamma_n, e].
#include <memory>
#include <string>
#include <vector>

#include "law_settings.hpp"
#include "pair_gran_hooke_history.h"

namespace cor::lammps {

class PairGranCor : public LAMMPS_NS::PairGranHookeHistory {
 public:
  static constexpr int kShear = 0, kGamma = 3, kE = 4, kHistory = 5;

  explicit PairGranCor(LAMMPS_NS::LAMMPS* lmp);
  void compute(int eflag, int vflag) override;
  void settings(int narg, char** arg) override;
  void coeff(int narg, char** arg) override;
  void init_style() override;
  void transfer_history(double* source, double* target) override;
  double single(int i, int j, int itype, int jtype, double rsq, double factor_coul, double factor_lj,
                double& fforce) override;

  // For the wall fix (which takes the restitution settings and materials from the pair) and the summary.
  const LawSettings& law_settings() const { return law_; }
  const TypeMaterials& type_materials() const { return types_; }
  bool types_mapped() const { return !types_.materials.empty(); }
  double temperature(int i) const;  // of local/ghost atom i, K (0: room temperature)
  std::vector<ContactRecord>& records() { return records_; }

 private:
  void first_overlap(int i, int j, double vn, double r_eff, double m_eff, double* history);

  LawSettings law_;
  TypeMaterials types_;
  std::shared_ptr<const dem::RestitutionModel> model_;
  double* temperature_atom_ = nullptr;  // per-atom temperature (refreshed every compute)
  std::vector<ContactRecord> records_;
};

}  // namespace cor::lammps

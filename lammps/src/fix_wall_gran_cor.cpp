#include "fix_wall_gran_cor.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>

#include "atom.h"
#include "error.h"
#include "force.h"
#include "modify.h"
#include "pair_gran_cor.hpp"
#include "style_errors.hpp"
#include "update.h"
#include "utils.h"

using namespace LAMMPS_NS;

namespace cor::lammps {

namespace {
constexpr int kXPlane = 0, kYPlane = 1, kZPlane = 2;  // FixWallGran's wallstyle values for planes
}

WallArguments::WallArguments(LAMMPS* lmp, int narg, char** arg) {
  const std::string usage =
      "fix wall/gran/cor needs: KN KT MU material NAME xplane|yplane|zplane LO HI [tangential_damping R]";
  if (narg < 9 || std::strcmp(arg[6], "material") != 0) lmp->error->all(FLERR, usage);
  material = arg[7];
  const std::string wall = arg[8];
  if (wall != "xplane" && wall != "yplane" && wall != "zplane")
    lmp->error->all(FLERR, "fix wall/gran/cor: only plane walls (xplane, yplane, zplane) are supported, got '" +
                               wall + "'");
  if (narg < 11) lmp->error->all(FLERR, usage);
  for (int k = 11; k < narg; ++k) {
    const std::string key = arg[k];
    if (key == "tangential_damping" && k + 1 < narg) {
      tangential_ratio = utils::numeric(FLERR, arg[++k], false, lmp);
      if (tangential_ratio < 0) lmp->error->all(FLERR, "fix wall/gran/cor: tangential_damping must be >= 0");
    } else {
      lmp->error->all(FLERR, "fix wall/gran/cor: unsupported keyword '" + key + "' (wiggle, shear, contacts are not)");
    }
  }
  const std::string kt = std::strcmp(arg[4], "NULL") == 0
                             ? fmt::format("{:.17g}", 2.0 / 7.0 * utils::numeric(FLERR, arg[3], false, lmp))
                             : std::string(arg[4]);
  words = {arg[0], arg[1], "wall/gran", "hooke/history", arg[3], kt, "0", "0", arg[5], "1", arg[8], arg[9], arg[10]};
  for (std::string& w : words) argv.push_back(w.data());
}

FixWallGranCor::FixWallGranCor(LAMMPS* lmp, int narg, char** arg)
    : WallArguments(lmp, narg, arg), FixWallGran(lmp, argc(), argv.data()) {
  delete[] style;
  style = utils::strdup("wall/gran/cor");
  // Room for gamma_n and e beside the shear (the base allocated 3 per atom).
  size_history = kHistory;
  grow_arrays(atom->nmax);
  for (int i = 0; i < atom->nlocal; ++i)
    for (int k = 0; k < size_history; ++k) history_one[i][k] = 0;
}

void FixWallGranCor::init() {
  FixWallGran::init();
  if (fix_rigid) error->all(FLERR, "fix wall/gran/cor does not support rigid bodies (fix rigid)");
  pair_ = dynamic_cast<PairGranCor*>(force->pair);
  if (!pair_) error->all(FLERR, "fix wall/gran/cor needs pair_style gran/cor (it takes the restitution law from it)");
  if (!pair_->types_mapped()) error->all(FLERR, "fix wall/gran/cor: pair_coeff * * must name one material per atom type");
  const LawSettings& law = pair_->law_settings();
  bool has_temperature = !law.temperature_atom.empty();
  for (double T : pair_->type_materials().temperatures_K) has_temperature = has_temperature || T > 0;
  try {
    check_table_fits(law, pair_->type_materials(), {material}, has_temperature);
    model_ = build_model(law, pair_->type_materials(), {material});
  } catch (const std::exception& e) {
    error->all(FLERR, std::string("fix wall/gran/cor ") + id + ": " + e.what());
  }
  if (tangential_ratio < 0) tangential_ratio = law.tangential_damping_ratio;
  record_ = law.record;
}

void FixWallGranCor::post_force_respa(int, int, int) {
  error->all(FLERR, "fix wall/gran/cor does not support run_style respa");
}

void FixWallGranCor::post_force(int) {
  history_update = update->setupflag ? 0 : 1;
  double** x = atom->x;
  double** v = atom->v;
  double** f = atom->f;
  double** omega = atom->omega;
  double** torque = atom->torque;
  const double* radius = atom->radius;
  const double* rmass = atom->rmass;
  const int* mask = atom->mask;
  const int* type = atom->type;
  const int ntypes = atom->ntypes;
  double vwall[3] = {0, 0, 0};
  const int axis_index = wallstyle == kXPlane ? 0 : wallstyle == kYPlane ? 1 : 2;
  for (int i = 0; i < atom->nlocal; ++i) {
    if (!(mask[i] & groupbit)) continue;
    // signed distance to the nearer of the two planes, along the axis (from the wall to the centre)
    const double to_lo = x[i][axis_index] - lo, to_hi = hi - x[i][axis_index];
    double d[3] = {0, 0, 0};
    d[axis_index] = to_lo < to_hi ? to_lo : -to_hi;
    const double rsq = d[axis_index] * d[axis_index];
    double* h = history_one[i];
    if (rsq > radius[i] * radius[i]) {
      for (int k = 0; k < kHistory; ++k) h[k] = 0;
      continue;
    }
    const double m_eff = rmass[i];
    if (h[kE] <= 0) {  // first overlap: e from the law at this contact's normal approach speed
      const double vn = -(v[i][0] * d[0] + v[i][1] * d[1] + v[i][2] * d[2]) / std::sqrt(rsq);
      // the wall's material follows the types' in the model; the wall takes the particle's temperature
      const double T = pair_->temperature(i);
      const Partners partners{type[i] - 1, ntypes, T, T, true};
      const ContactDamping damping =
          damping_or_error(error, "fix wall/gran/cor", *model_, impact_of(vn, partners, radius[i], m_eff), kn);
      h[kE] = damping.e;
      h[kGamma] = damping.gamma_n;
      if (record_)
        records_.push_back({static_cast<long long>(update->ntimestep), static_cast<long long>(atom->tag[i]), 0, type[i],
                            -1 /* cor_summary numbers the walls */, std::max(vn, 0.0), damping.e});
    }
    // LAMMPS's own hooke/history wall force with this contact's damping.
    gamman = h[kGamma];
    gammat = tangential_ratio * gamman;
    hooke_history(rsq, d[0], d[1], d[2], vwall, v[i], f[i], omega[i], torque[i], radius[i], m_eff, h, nullptr);
  }
}

}  // namespace cor::lammps

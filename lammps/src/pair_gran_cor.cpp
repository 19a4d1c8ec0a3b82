#include "pair_gran_cor.hpp"

#include "style_errors.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>

#include "atom.h"
#include "error.h"
#include "fix.h"
#include "fix_neigh_history.h"
#include "force.h"
#include "modify.h"
#include "neigh_list.h"
#include "update.h"

using namespace LAMMPS_NS;

namespace cor::lammps {

namespace {
std::vector<std::string> words_of(int narg, char** arg, int first) {
  std::vector<std::string> words;
  for (int k = first; k < narg; ++k) words.emplace_back(arg[k]);
  return words;
}
}  // namespace

PairGranCor::PairGranCor(LAMMPS* lmp) : PairGranHookeHistory(lmp) {
  size_history = kHistory;  // read by init_style when it creates the history fix
  nondefault_history_transfer = 1;
  single_enable = 0;
}

void PairGranCor::settings(int narg, char** arg) {
  if (narg < 3) error->all(FLERR, "pair_style gran/cor needs KN KT MU (KT may be NULL: 2/7 KN), then keywords");
  kn = utils::numeric(FLERR, arg[0], false, lmp);
  kt = std::strcmp(arg[1], "NULL") == 0 ? 2.0 / 7.0 * kn : utils::numeric(FLERR, arg[1], false, lmp);
  xmu = utils::numeric(FLERR, arg[2], false, lmp);
  if (!(kn > 0) || !(kt > 0) || !(xmu >= 0))
    error->all(FLERR, "pair_style gran/cor: KN and KT must be > 0 and MU >= 0");
  gamman = gammat = 0;  // per contact, from e (history)
  dampflag = 1;
  limit_damping = 0;
  try {
    law_ = parse_law_settings(words_of(narg, arg, 3), "pair_style gran/cor");
  } catch (const std::exception& e) {
    error->all(FLERR, e.what());
  }
}

void PairGranCor::coeff(int narg, char** arg) {
  if (narg < 2 || std::strcmp(arg[0], "*") != 0 || std::strcmp(arg[1], "*") != 0)
    error->all(FLERR, "pair_coeff for gran/cor must be '* * MATERIAL_OF_TYPE_1 ... MATERIAL_OF_TYPE_N'");
  try {
    types_ = parse_type_materials(words_of(narg, arg, 2), atom->ntypes, "pair gran/cor");
  } catch (const std::exception& e) {
    error->all(FLERR, e.what());
  }
  PairGranHookeHistory::coeff(2, arg);  // allocates and sets every type pair
}

void PairGranCor::init_style() {
  PairGranHookeHistory::init_style();
  if (fix_rigid) error->all(FLERR, "pair gran/cor does not support rigid bodies (fix rigid)");
  if (!types_mapped()) error->all(FLERR, "pair gran/cor: pair_coeff * * must name one material per atom type");
  if (!law_.temperature_atom.empty()) {
    int flag = -1, cols = -1;
    const int index = atom->find_custom(law_.temperature_atom.c_str(), flag, cols);
    if (index < 0 || flag != 1 || cols != 0)
      error->all(FLERR, "pair gran/cor: temperature_atom " + law_.temperature_atom +
                            " is not a per-atom double property (fix property/atom d_" + law_.temperature_atom +
                            " ghost yes)");
  }
  bool has_temperature = !law_.temperature_atom.empty();
  for (double T : types_.temperatures_K) has_temperature = has_temperature || T > 0;
  try {
    check_table_fits(law_, types_, {}, has_temperature);
    model_ = build_model(law_, types_);
  } catch (const std::exception& e) {
    error->all(FLERR, std::string("pair gran/cor: ") + e.what());
  }
}

double PairGranCor::temperature(int i) const {
  if (temperature_atom_) return temperature_atom_[i];
  return types_.temperatures_K[static_cast<size_t>(atom->type[i] - 1)];
}

void PairGranCor::transfer_history(double* source, double* target) {
  for (int k = kShear; k < kShear + 3; ++k) target[k] = -source[k];  // the shear seen from the partner
  target[kGamma] = source[kGamma];
  target[kE] = source[kE];
}

double PairGranCor::single(int, int, int, int, double, double, double, double&) {
  error->all(FLERR, "pair gran/cor has no single() (compute pair/local and the like are not supported)");
  return 0;
}

void PairGranCor::first_overlap(int i, int j, double vn, double r_eff, double m_eff, double* history) {
  const Partners partners{atom->type[i] - 1, atom->type[j] - 1, temperature(i), temperature(j), false};
  const ContactDamping damping =
      damping_or_error(error, "pair gran/cor", *model_, impact_of(vn, partners, r_eff, m_eff), kn);
  history[kE] = damping.e;
  history[kGamma] = damping.gamma_n;
  if (law_.record && (force->newton_pair || j < atom->nlocal || atom->tag[i] < atom->tag[j]))  // once over all ranks
    records_.push_back({static_cast<long long>(update->ntimestep), static_cast<long long>(atom->tag[i]),
                        static_cast<long long>(atom->tag[j]), atom->type[i], atom->type[j], std::max(vn, 0.0),
                        damping.e});
}

void PairGranCor::compute(int eflag, int vflag) {
  ev_init(eflag, vflag);
  const bool update_history = !update->setupflag;
  if (!law_.temperature_atom.empty()) {
    int flag = -1, cols = -1;
    temperature_atom_ = atom->dvector[atom->find_custom(law_.temperature_atom.c_str(), flag, cols)];
  }
  double** x = atom->x;
  double** v = atom->v;
  double** f = atom->f;
  double** omega = atom->omega;
  double** torque = atom->torque;
  const double* radius = atom->radius;
  const double* rmass = atom->rmass;
  const int* mask = atom->mask;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;
  const double tangential_ratio = dampflag ? law_.tangential_damping_ratio : 0.0;

  for (int ii = 0; ii < list->inum; ++ii) {
    const int i = list->ilist[ii];
    const double radi = radius[i];
    int* touch = fix_history->firstflag[i];
    double* histories = fix_history->firstvalue[i];
    const int* jlist = list->firstneigh[i];
    for (int jj = 0; jj < list->numneigh[i]; ++jj) {
      const int j = jlist[jj] & NEIGHMASK;
      double* h = &histories[kHistory * jj];
      const double dx = x[i][0] - x[j][0], dy = x[i][1] - x[j][1], dz = x[i][2] - x[j][2];
      const double rsq = dx * dx + dy * dy + dz * dz;
      const double radj = radius[j];
      const double radsum = radi + radj;
      if (rsq >= radsum * radsum) {  // apart: the contact (if any) has ended and forgets everything
        touch[jj] = 0;
        for (int k = 0; k < kHistory; ++k) h[k] = 0;
        continue;
      }
      const double r = std::sqrt(rsq), rinv = 1 / r, rsqinv = 1 / rsq;
      // relative velocity; its component along the centre line (vnnr < 0: approaching)
      const double vr[3] = {v[i][0] - v[j][0], v[i][1] - v[j][1], v[i][2] - v[j][2]};
      const double vnnr = vr[0] * dx + vr[1] * dy + vr[2] * dz;
      const double vt[3] = {vr[0] - dx * vnnr * rsqinv, vr[1] - dy * vnnr * rsqinv, vr[2] - dz * vnnr * rsqinv};
      // surface velocity of the rotation at the contact point, over r
      const double wr[3] = {(radi * omega[i][0] + radj * omega[j][0]) * rinv,
                            (radi * omega[i][1] + radj * omega[j][1]) * rinv,
                            (radi * omega[i][2] + radj * omega[j][2]) * rinv};
      double m_eff = rmass[i] * rmass[j] / (rmass[i] + rmass[j]);
      if (mask[i] & freeze_group_bit) m_eff = rmass[j];
      if (mask[j] & freeze_group_bit) m_eff = rmass[i];

      if (h[kE] <= 0) first_overlap(i, j, -vnnr * rinv, radi * radj / radsum, m_eff, h);
      touch[jj] = 1;
      const double gamma_n = h[kGamma], gamma_t = tangential_ratio * gamma_n;

      // normal: spring on the overlap and the dashpot of this contact's e
      double ccel = kn * (radsum - r) * rinv - m_eff * gamma_n * vnnr * rsqinv;
      if (limit_damping && ccel < 0) ccel = 0;

      // tangential: relative velocity at the contact point, the spring elongation kept in the tangent plane
      const double vtr[3] = {vt[0] - (dz * wr[1] - dy * wr[2]), vt[1] - (dx * wr[2] - dz * wr[0]),
                             vt[2] - (dy * wr[0] - dx * wr[1])};
      if (update_history)
        for (int k = 0; k < 3; ++k) h[kShear + k] += vtr[k] * dt;
      const double spring_len = std::sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
      const double along = (h[0] * dx + h[1] * dy + h[2] * dz) * rsqinv;
      if (update_history) {
        h[0] -= along * dx;
        h[1] -= along * dy;
        h[2] -= along * dz;
      }
      double fs[3];
      for (int k = 0; k < 3; ++k) fs[k] = -(kt * h[k] + m_eff * gamma_t * vtr[k]);
      // Coulomb: the tangential force at most mu |F_n|; the spring is cut back to match when it slides
      const double fs_mag = std::sqrt(fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]);
      const double fn_limit = xmu * std::fabs(ccel * r);
      if (fs_mag > fn_limit) {
        if (spring_len != 0) {
          const double scale = fn_limit / fs_mag;
          for (int k = 0; k < 3; ++k) {
            const double dashpot = m_eff * gamma_t * vtr[k] / kt;
            h[k] = scale * (h[k] + dashpot) - dashpot;
            fs[k] *= scale;
          }
        } else {
          fs[0] = fs[1] = fs[2] = 0;
        }
      }
      const double fx = dx * ccel + fs[0], fy = dy * ccel + fs[1], fz = dz * ccel + fs[2];
      const double tor[3] = {rinv * (dy * fs[2] - dz * fs[1]), rinv * (dz * fs[0] - dx * fs[2]),
                             rinv * (dx * fs[1] - dy * fs[0])};
      f[i][0] += fx;
      f[i][1] += fy;
      f[i][2] += fz;
      for (int k = 0; k < 3; ++k) torque[i][k] -= radi * tor[k];
      if (newton_pair || j < nlocal) {
        f[j][0] -= fx;
        f[j][1] -= fy;
        f[j][2] -= fz;
        for (int k = 0; k < 3; ++k) torque[j][k] -= radj * tor[k];
      }
      if (evflag) ev_tally_xyz(i, j, nlocal, newton_pair, 0.0, 0.0, fx, fy, fz, dx, dy, dz);
    }
  }
}

}  // namespace cor::lammps

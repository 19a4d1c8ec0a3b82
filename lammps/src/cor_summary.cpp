#include "cor_summary.hpp"

#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "atom.h"
#include "comm.h"
#include "cor/common/csv.hpp"
#include "cor/common/files.hpp"
#include "error.h"
#include "fix_wall_gran_cor.hpp"
#include "force.h"
#include "lammps.h"
#include "modify.h"
#include "pair_gran_cor.hpp"
#include "timer.h"
#include "update.h"

using namespace LAMMPS_NS;

namespace cor::lammps {

namespace {

constexpr int kFields = 7;  // step, id_a, id_b, type_a, partner, impact speed, e

// Every rank's records on rank 0, sorted (the order does not depend on the number of ranks).
std::vector<ContactRecord> gather_records(MPI_Comm world, int me, int nprocs, const std::vector<ContactRecord>& mine) {
  std::vector<double> packed;
  for (const ContactRecord& r : mine)
    packed.insert(packed.end(), {static_cast<double>(r.step), static_cast<double>(r.id_a),
                                 static_cast<double>(r.id_b), static_cast<double>(r.type_a),
                                 static_cast<double>(r.partner), r.impact_speed_mps, r.e});
  int count = static_cast<int>(packed.size());
  std::vector<int> counts(static_cast<size_t>(nprocs)), offsets(static_cast<size_t>(nprocs));
  MPI_Gather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  int total = 0;
  for (int p = 0; p < nprocs; ++p) offsets[static_cast<size_t>(p)] = total, total += counts[static_cast<size_t>(p)];
  std::vector<double> all(me == 0 ? static_cast<size_t>(total) : 0);
  MPI_Gatherv(packed.data(), count, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE, 0, world);
  std::vector<ContactRecord> records;
  for (size_t k = 0; k + kFields <= all.size(); k += kFields)
    records.push_back({static_cast<long long>(all[k]), static_cast<long long>(all[k + 1]),
                       static_cast<long long>(all[k + 2]), static_cast<int>(all[k + 3]), static_cast<int>(all[k + 4]),
                       all[k + 5], all[k + 6]});
  std::sort(records.begin(), records.end(), [](const ContactRecord& a, const ContactRecord& b) {
    return std::tie(a.step, a.id_a, a.id_b, a.partner) < std::tie(b.step, b.id_a, b.id_b, b.partner);
  });
  return records;
}

nlohmann::json e_statistics(const std::vector<ContactRecord>& records) {
  constexpr int kBins = 100;  // e in [0, 1] by 0.01
  std::vector<long> counts(kBins, 0);
  double sum = 0, lo = 1, hi = 0;
  long walls = 0;
  for (const ContactRecord& r : records) {
    sum += r.e;
    lo = std::min(lo, r.e);
    hi = std::max(hi, r.e);
    walls += r.partner < 0;
    counts[static_cast<size_t>(std::clamp(static_cast<int>(r.e * kBins), 0, kBins - 1))] += 1;
  }
  nlohmann::json j;
  j["contacts"] = records.size();
  j["pair_contacts"] = static_cast<long>(records.size()) - walls;
  j["wall_contacts"] = walls;
  j["mean"] = records.empty() ? 0.0 : sum / static_cast<double>(records.size());
  j["min"] = records.empty() ? 0.0 : lo;
  j["max"] = records.empty() ? 0.0 : hi;
  j["histogram_bin_width"] = 1.0 / kBins;
  j["histogram_counts"] = counts;  // bin k: e in [k/100, (k+1)/100)
  return j;
}

}  // namespace

void CorSummary::command(int narg, char** arg) {
  if (narg != 1 && narg != 3) error->all(FLERR, "cor_summary needs SUMMARY.json [contacts CONTACTS.csv]");
  if (narg == 3 && std::string(arg[1]) != "contacts") error->all(FLERR, "cor_summary: unknown keyword '" + std::string(arg[1]) + "'");
  const std::string summary_path = arg[0];
  const std::string contacts_path = narg == 3 ? arg[2] : "";

  std::vector<ContactRecord> mine;
  std::vector<std::string> partners;  // wall fix IDs by index
  if (auto* pair = dynamic_cast<PairGranCor*>(force->pair)) mine = pair->records();
  int wall_index = 0;
  for (int k = 0; k < modify->nfix; ++k)
    if (auto* wall = dynamic_cast<FixWallGranCor*>(modify->fix[k])) {
      for (ContactRecord r : wall->records()) {
        r.partner = -1 - wall_index;
        mine.push_back(r);
      }
      partners.push_back(wall->id);
      ++wall_index;
    }
  const std::vector<ContactRecord> records = gather_records(world, comm->me, comm->nprocs, mine);

  double z_sum = 0, z_max = -1e300;
  for (int i = 0; i < atom->nlocal; ++i) z_sum += atom->x[i][2], z_max = std::max(z_max, atom->x[i][2]);
  double z_sum_all = 0, z_max_all = 0;
  MPI_Allreduce(&z_sum, &z_sum_all, 1, MPI_DOUBLE, MPI_SUM, world);
  MPI_Allreduce(&z_max, &z_max_all, 1, MPI_DOUBLE, MPI_MAX, world);
  if (comm->me != 0) return;

  const auto particles = static_cast<double>(atom->natoms);
  const double wall_s = timer->get_wall(Timer::TOTAL);
  const long steps = static_cast<long>(update->nsteps);
  nlohmann::json j;
  j["engine"] = std::string("LAMMPS ") + lmp->version;
  j["ranks"] = comm->nprocs;
  j["particles"] = static_cast<long>(atom->natoms);
  j["steps"] = steps;
  j["wall_s"] = wall_s;
  j["particle_steps_per_s"] = wall_s > 0 ? particles * static_cast<double>(steps) / wall_s : 0.0;
  j["final_mean_z_m"] = particles > 0 ? z_sum_all / particles : 0.0;
  j["final_max_z_m"] = z_max_all;
  j["first_overlap_e"] = e_statistics(records);
  if (!contacts_path.empty()) j["first_overlap_e"]["file"] = contacts_path;
  try {
    if (!contacts_path.empty()) {
      // type_b 0 and the wall fix's ID in `wall` for a wall contact
      CsvWriter csv({"step", "id_a", "id_b", "type_a", "type_b", "wall", "impact_speed_mps", "e"});
      auto exact = [](double v) {
        std::ostringstream o;
        o.precision(17);
        o << v;
        return o.str();
      };
      for (const ContactRecord& r : records) {
        const bool wall = r.partner < 0;
        csv.add_row({std::to_string(r.step), std::to_string(r.id_a), std::to_string(r.id_b), std::to_string(r.type_a),
                     std::to_string(wall ? 0 : r.partner), wall ? partners[static_cast<size_t>(-1 - r.partner)] : "",
                     exact(r.impact_speed_mps), exact(r.e)});
      }
      csv.save(contacts_path);
    }
    write_file_atomic(summary_path, j.dump(2) + "\n");
  } catch (const std::exception& e) {
    error->one(FLERR, std::string("cor_summary: ") + e.what());
  }
}

}  // namespace cor::lammps

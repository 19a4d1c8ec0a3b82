#pragma once
// The restitution settings of pair gran/cor, parsed from its keywords, and the per-type material mapping
// of its pair_coeff line. No LAMMPS types here: the styles hand in words and get cor::Error naming the
// keyword on bad input (the styles turn it into a LAMMPS error). The law itself is the DEM's
// (cor::dem::make_restitution: the fitting library's table law, Thornton, the low-speed rule and e cap).
#include <memory>
#include <string>
#include <vector>

#include "cor/dem/restitution.hpp"

namespace cor::lammps {

struct LawSettings {
  dem::RestitutionSpec spec;             // kind, e, table, materials_file, low-speed rule
  double tangential_damping_ratio = 0.5; // gamma_t / gamma_n (LAMMPS's default for gamma_t NULL)
  std::string temperature_atom;          // name of a per-atom double property (fix property/atom d_NAME)
  bool nearest_band = false;             // `bands nearest`: accept an E* outside the table's bands, as cor dem does
  bool record = true;                    // `record no`: keep no per-contact record (long runs of many particles)
};

// Parses `keyword value ...` words (restitution constant E | table FILE|default | thornton, wall_e,
// materials_file, e_max, slow_speed, tangential_damping, temperature_atom, bands exact|nearest,
// record yes|no). `style` names the style in
// messages. Throws cor::Error naming the keyword.
LawSettings parse_law_settings(const std::vector<std::string>& words, const std::string& style);

// The per-type mapping of `pair_coeff * * M1 ... Mn [temperature T1 ... Tn]`: one material per atom type.
struct TypeMaterials {
  std::vector<std::string> materials;   // [type - 1]
  std::vector<double> temperatures_K;   // [type - 1]; 0 = room temperature
};
TypeMaterials parse_type_materials(const std::vector<std::string>& words, int ntypes, const std::string& style);

// The model for the deck's materials: the types' materials, then `extra` (a wall's material, index
// ntypes). Throws cor::Error naming an unknown material, an unreadable or invalid table, an e out of range.
std::shared_ptr<const dem::RestitutionModel> build_model(const LawSettings& settings, const TypeMaterials& types,
                                                         const std::vector<std::string>& extra = {});

// Kind table only: refuses (cor::Error naming the pair, its E* and the table) a pair of the deck whose E* lies
// in none of the table's bands (unless settings.nearest_band), and a temperature (per type, or per atom) for
// a pair without a temperature factor in the table. `extra` as for build_model.
void check_table_fits(const LawSettings& settings, const TypeMaterials& types, const std::vector<std::string>& extra,
                      bool has_temperature);

// What a contact keeps from its first overlap: e from the model for this impact (a negative normal speed, a
// contact starting while separating, counts as 0) and the normal damping rate gamma_n = eta_n / m_eff
// (LAMMPS's gran/hooke convention, F = m_eff gamma_n v_n) through the DEM's damping-from-e (Eq. 48), with
// m_eff = impact.reduced_mass_kg. The one path of the pair and the wall. Throws cor::Error from the law.
struct ContactDamping {
  double e = 0, gamma_n = 0;
};
ContactDamping contact_damping(const dem::RestitutionModel& model, dem::ImpactInfo impact, double kn_N_per_m);

// The impact as the model sees it: materials are indices into build_model's names (type - 1; a wall's is ntypes).
struct Partners {
  int material_a = 0, material_b = 0;
  double temperature_a_K = 0, temperature_b_K = 0;
  bool wall = false;
};
dem::ImpactInfo impact_of(double normal_speed_mps, const Partners& partners, double r_eff_m, double m_eff_kg);

// One first overlap: what the per-contact record holds.
struct ContactRecord {
  long long step = 0;
  long long id_a = 0;      // the particle's atom ID
  long long id_b = 0;      // the other particle's atom ID (0 for a wall)
  int type_a = 0;          // the particle's atom type
  int partner = 0;         // the other particle's type, or -1 - (wall fix index) for a wall
  double impact_speed_mps = 0;
  double e = 0;
};

}  // namespace cor::lammps

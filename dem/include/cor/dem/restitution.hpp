#pragma once
// Restitution per contact, through one interface with three kinds (constant, coefficient table, Thornton).
// The engine asks once per contact, at first overlap, with the normal approach speed and the pair; the
// answer is stored in the contact's history until the contact ends.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cor::dem {

struct ImpactInfo {
  double normal_speed_mps = 0;    // normal approach speed at first overlap (>= 0)
  int material_a = 0;             // the particle's material index
  int material_b = 0;             // the partner's (particle or wall) material index
  double temperature_a_K = 0;     // 0 = room temperature (no temperature factor)
  double temperature_b_K = 0;     // the partner's temperature (a wall: that of the particle)
  double reduced_radius_m = 0;    // R* (a wall: R)
  double reduced_mass_kg = 0;     // m* (a wall: m)
  bool partner_is_wall = false;
};

// How the contacts of a run used a dynamic law: counted at each new contact (thread-safe), reported in
// summary.json and on stdout. The constant kind counts nothing.
struct RestitutionUsage {
  long contacts = 0;             // contacts the law was asked for
  long clamped = 0;              // the table's clamp [e_min, e_max] applied
  long capped = 0;               // the DEM's low-speed cap e_max applied (LowSpeedRule)
  long below_slow_speed = 0;     // evaluated at slow_speed_mps instead of the contact's speed
  long outside_speed_range = 0;  // speed outside the speeds the band (or pair law) was fitted on
  long nearest_band = 0;         // E* in no band: the nearest band's law (only with nearest_band allowed)
  long outside_temperature_range = 0;  // temperature outside the factor's fitted temperatures, or near melting
};

class RestitutionModel {
 public:
  virtual ~RestitutionModel() = default;
  virtual RestitutionUsage usage() const { return {}; }
  // e in (0, 1] for this impact. Must be safe to call from several threads at once.
  virtual double coefficient(const ImpactInfo& impact) const = 0;
  // "constant 0.9", "table thesis default", ...: goes into outputs (the `law` column).
  virtual std::string description() const = 0;
};

// The low-speed limit of a dynamic law. The laws give e -> 1 as v -> 0, so a slow or enduring contact (a
// particle coming to rest, a resting bed) would be undamped and never settle. Two rules fix that:
//  - below slow_speed_mps the law is evaluated at slow_speed_mps (a fixed e for all slow impacts);
//  - e never exceeds e_max.
// Because e is fixed at first overlap, an enduring contact keeps the damping of its arrival.
// The constant kind is not limited: e = 1 there is a deliberate choice (energy-conserving tests).
struct LowSpeedRule {
  double e_max = 0.98;
  double slow_speed_mps = 0.05;
  void validate() const;
};

// What a case or the command line asks for. Kinds: "constant", "table", "thornton".
struct RestitutionSpec {
  std::string kind = "constant";
  double constant_e = 0.9;                     // kind constant
  std::optional<double> wall_constant_e;       // kind constant: e against walls (none: constant_e)
  std::optional<std::filesystem::path> table;  // kind table: a coefficient table JSON; default the thesis's
  std::optional<std::filesystem::path> materials_file;  // table/thornton: materials beyond the bundled ones
  LowSpeedRule low_speed;
  // kind table: a pair whose E* is in no band (or a table whose bands leave gaps) is refused unless this
  // is set; then the nearest band's law is used and counted (RestitutionUsage::nearest_band).
  bool nearest_band = false;
  // kind table: use the table's bootstrap replicate with this index instead of its best fit.
  std::optional<size_t> replicate;
};

// Builds the model for the given material names (index = material index of particles and walls).
// Throws cor::Error for an unknown kind or material, or an e outside (0, 1].
std::shared_ptr<const RestitutionModel> make_restitution(const RestitutionSpec& spec,
                                                         const std::vector<std::string>& material_names);

// The kinds the registry knows, for messages and --help.
std::vector<std::string> restitution_kinds();

}  // namespace cor::dem

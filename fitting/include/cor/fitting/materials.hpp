#pragma once
// Material properties for the restitution law: what E* (Eq. 61) and Thornton's model need, each value
// with its source. The default database is data_samples/fitting/materials.csv, compiled into the
// library at build time so that an installed `cor` works away from the source tree.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace cor::fitting {

struct Material {
  std::string name;
  double E_GPa = 0;
  double poisson = 0;
  double density_kg_m3 = 0;
  double yield_strength_MPa = 0;
  double T_melt_K = 0;
  std::string source;  // where each value comes from, "E,nu: ...; density: ...; ..."
};

class MaterialDatabase {
 public:
  // The database bundled with the program (data_samples/fitting/materials.csv at build time).
  static MaterialDatabase bundled();
  // A CSV with the columns of materials.csv (name,E_GPa,poisson,density_kg_m3,yield_strength_MPa,
  // T_melt_K and optionally source_* / note); errors name the file and line.
  static MaterialDatabase load(const std::filesystem::path& path);
  static MaterialDatabase parse(const std::string& csv_text, const std::string& source_name);

  // Entries of `other` replace entries of the same name (users override the bundled values).
  void merge(const MaterialDatabase& other);
  void add(Material material);  // validates; replaces an entry of the same name

  // Throws cor::Error "unknown material 'x' (known: a, b, ...)".
  const Material& get(const std::string& name) const;
  bool contains(const std::string& name) const { return materials_.count(name) != 0; }
  std::vector<std::string> names() const;

 private:
  std::map<std::string, Material> materials_;
};

// Hertz effective modulus (Eq. 61): 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2, in GPa.
double effective_modulus_GPa(const Material& a, const Material& b);
double effective_modulus_GPa(double E1_GPa, double nu1, double E2_GPa, double nu2);

}  // namespace cor::fitting

#pragma once
// The dynamic kinds: thin adapters over the fitting library's law (the DEM does not re-implement it).
#include <memory>
#include <string>
#include <vector>

#include "cor/dem/restitution.hpp"
#include "cor/fitting/materials.hpp"
#include "cor/fitting/table.hpp"

namespace cor::dem {

// The bundled materials with the spec's file merged over them; the spec's table (the thesis's without one).
fitting::MaterialDatabase material_database(const RestitutionSpec& spec);
fitting::CoefficientTable spec_table(const RestitutionSpec& spec);

std::shared_ptr<const RestitutionModel> make_table_law(const RestitutionSpec& spec,
                                                       const std::vector<std::string>& material_names);
std::shared_ptr<const RestitutionModel> make_thornton_law(const RestitutionSpec& spec,
                                                          const std::vector<std::string>& material_names);

}  // namespace cor::dem

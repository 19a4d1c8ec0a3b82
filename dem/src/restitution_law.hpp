#pragma once
// The dynamic kinds: thin adapters over the fitting library's law (the DEM does not re-implement it).
#include <memory>
#include <string>
#include <vector>

#include "cor/dem/restitution.hpp"

namespace cor::dem {

std::shared_ptr<const RestitutionModel> make_table_law(const RestitutionSpec& spec,
                                                       const std::vector<std::string>& material_names);
std::shared_ptr<const RestitutionModel> make_thornton_law(const RestitutionSpec& spec,
                                                          const std::vector<std::string>& material_names);

}  // namespace cor::dem

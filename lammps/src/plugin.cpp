// The cor styles as a LAMMPS plugin (`plugin load libcor_lammps_plugin.so`), for a LAMMPS built from source
// with the PLUGIN package (docs/lammps.md).
#include "lammpsplugin.h"
#include "style_creators.hpp"
#include "version.h"

namespace {
void* pair_creator(void* lmp) { return cor::lammps::create_pair(static_cast<LAMMPS_NS::LAMMPS*>(lmp)); }
void* wall_creator(void* lmp, int narg, char** arg) {
  return cor::lammps::create_wall(static_cast<LAMMPS_NS::LAMMPS*>(lmp), narg, arg);
}
void* summary_creator(void* lmp) { return cor::lammps::create_summary(static_cast<LAMMPS_NS::LAMMPS*>(lmp)); }
}  // namespace

extern "C" void lammpsplugin_init(void* lmp, void* handle, void* regfunc) {
  auto register_plugin = reinterpret_cast<lammpsplugin_regfunc>(regfunc);
  lammpsplugin_t plugin;
  plugin.version = LAMMPS_VERSION;
  plugin.author = "cor toolkit";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "gran/cor";
  plugin.info = "linear spring-dashpot granular pair, damping from the cor restitution law at first overlap";
  plugin.creator.v1 = &pair_creator;
  register_plugin(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "wall/gran/cor";
  plugin.info = "plane walls of the cor restitution law (needs pair gran/cor)";
  plugin.creator.v2 = &wall_creator;
  register_plugin(&plugin, lmp);

  plugin.style = "command";
  plugin.name = "cor_summary";
  plugin.info = "summary.json and the first-overlap e of every cor contact";
  plugin.creator.v1 = &summary_creator;
  register_plugin(&plugin, lmp);
}

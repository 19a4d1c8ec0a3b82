#include <CLI/CLI.hpp>
void register_dem(CLI::App& app) { app.add_subcommand("dem", "soft-sphere DEM"); }

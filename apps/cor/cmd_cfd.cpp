// cor cfd: the coupled CFD-DEM runs (docs/cfd.md). `run` runs a case file: settling, then gas and
// particles together; time series, velocity profiles, summary JSON and plots in the output folder.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "cor/cfd/case.hpp"
#include "cor/cfd/run.hpp"
#include "cor/common/files.hpp"

namespace {

using namespace cor::cfd;

struct CfdRunCommand {
  std::string case_file, out, restitution, summary;
  bool quiet = false;
};

void run_cfd_command(const CfdRunCommand& o) {
  const std::optional<std::string> restitution = o.restitution.empty() ? std::nullopt : std::optional(o.restitution);
  const CfdCase c = load_cfd_case(o.case_file, restitution);
  CfdRunOptions options;
  options.out_dir = o.out.empty() ? std::filesystem::path("out/cfd") / c.name : std::filesystem::path(o.out);
  options.progress = !o.quiet;
  const nlohmann::json s = run_cfd_case(c, options);
  if (!o.summary.empty()) cor::write_file_atomic(o.summary, s.dump(2) + "\n");
  if (o.quiet) return;
  std::printf("%s (%s): %zu particles, bed expansion %.3f, dp %.1f +- %.1f Pa (bed weight %.1f Pa/m^2), "
              "KE per particle %.3g J translational, %.3g J rotational; %.0f s wall per simulated s\noutputs in %s\n",
              c.name.c_str(), s["restitution"].get<std::string>().c_str(), s["particles"].get<size_t>(),
              s["bed_expansion_ratio"].get<double>(), s["dp_mean_Pa"].get<double>(), s["dp_std_Pa"].get<double>(),
              s["bed_weight_per_area_Pa"].get<double>(), s["ke_translational_J"].get<double>(),
              s["ke_rotational_J"].get<double>(), s["wall_s_per_simulated_s"].get<double>(), options.out_dir.c_str());
}

void add_run(CLI::App& cfd) {
  auto o = std::make_shared<CfdRunCommand>();
  CLI::App* cmd = cfd.add_subcommand("run", "run a CFD-DEM case file (JSON, see docs/cfd.md)");
  cmd->add_option("case", o->case_file, "case file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "output folder (default out/cfd/<case>)");
  cmd->add_option("--restitution", o->restitution, "replace the case's restitution: constant:E or table (the dynamic law)");
  cmd->add_option("--summary", o->summary, "also write the summary JSON here");
  cmd->add_flag("--quiet", o->quiet, "no progress, no report");
  cmd->callback([o] { run_cfd_command(*o); });
}

}  // namespace

void register_cfd(CLI::App& app) {
  CLI::App* cfd = app.add_subcommand("cfd", "coupled CFD-DEM (gas phase + DEM): the spouted bed");
  cfd->require_subcommand(1);
  add_run(*cfd);
}

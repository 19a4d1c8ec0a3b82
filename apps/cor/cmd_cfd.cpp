// cor cfd: the coupled CFD-DEM runs (docs/cfd.md). `run` runs a case file: settling, then gas and
// particles together; time series, velocity profiles, summary JSON and plots in the output folder.
#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "cor/cfd/run.hpp"

namespace {

using namespace cor::cfd;

struct CfdRunCommand {
  std::string case_file, out, restitution, summary;
  int threads = 0;
  bool quiet = false;
};

void run_cfd_command(const CfdRunCommand& o) {
  CaseFileRun run;
  run.case_file = o.case_file;
  run.out_dir = o.out;
  run.summary = o.summary;
  if (!o.restitution.empty()) run.restitution = o.restitution;
  run.threads = o.threads;
  run.quiet = o.quiet;
  run_cfd_case_file(run);
}

void add_run(CLI::App& cfd) {
  auto o = std::make_shared<CfdRunCommand>();
  CLI::App* cmd = cfd.add_subcommand("run", "run a CFD-DEM case file (JSON, see docs/cfd.md)");
  cmd->add_option("case", o->case_file, "case file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "output folder (default out/cfd/<case>)");
  cmd->add_option("--restitution", o->restitution, "replace the case's restitution: constant:E or table (the dynamic law)");
  cmd->add_option("--summary", o->summary, "also write the summary JSON here");
  cmd->add_option("--threads", o->threads, "DEM threads (default: the case's)");
  cmd->add_flag("--quiet", o->quiet, "no progress, no report");
  cmd->callback([o] { run_cfd_command(*o); });
}

}  // namespace

void register_cfd(CLI::App& app) {
  CLI::App* cfd = app.add_subcommand("cfd", "coupled CFD-DEM (gas phase + DEM): the spouted bed");
  cfd->require_subcommand(1);
  add_run(*cfd);
}

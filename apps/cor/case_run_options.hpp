#pragma once
// The options `cor dem run` and `cor cfd run` share. Both run a case file through cfd::CaseFileRun when
// it has a gas section, so they take the same case, output, summary, thread and quiet options, defined
// once here.
#include <CLI/CLI.hpp>
#include <string>

#include "cor/cfd/run.hpp"

inline CLI::App* add_case_run_command(CLI::App& parent, const std::string& help, const std::string& out_help,
                                      cor::cfd::CaseFileRun& run) {
  CLI::App* cmd = parent.add_subcommand("run", help);
  cmd->add_option("case", run.case_file, "case file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--summary", run.summary, "also write the summary JSON here");
  cmd->add_option("--out", run.out_dir, out_help);
  cmd->add_option("--threads", run.threads,
                  "DEM threads (default: the case's; 0 there = auto: all cores, or one when probing finds that faster)");
  cmd->add_flag("--quiet", run.quiet, "no progress, no report");
  cmd->add_flag("--nearest-band", run.overrides.nearest_band,
                "let pairs whose E* is in no band of the table (or a table with gaps) use the nearest band (counted)");
  cmd->add_option("--max-steps", run.max_steps, "refuse a run needing more time steps than this")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--ensemble", run.ensemble,
                  "also run the case on N bootstrap replicates of its table (OUT/replicate_<i>) and report each output's "
                  "2.5/50/97.5 % values (KEY_p025, KEY_p50, KEY_p975 in OUT/summary.json)");
  return cmd;
}

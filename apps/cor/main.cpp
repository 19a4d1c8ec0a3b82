// cor: drop-test frames -> COR per bounce -> fitted restitution law -> DEM validation.
// Exit status: 0 success (warnings may be printed), 1 the input or the run failed, 2 bad command line.
#include <malloc.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "cli_numbers.hpp"
#include "commands.inc"
#include "cor/common/error.hpp"

int main(int argc, char** argv) {
  // Frames are megabyte buffers allocated and freed thousands of times a second: keep them on the heap
  // instead of fresh mmap'd pages, whose page faults cost more than decoding a BMP.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  CLI::App app{"cor " COR_VERSION
               ": coefficients of restitution from drop-test video, a fitted dynamic restitution law, "
               "and a DEM that uses it"};
  app.set_version_flag("--version", std::string("cor ") + COR_VERSION);
  app.require_subcommand(1);
  register_all_commands(app);
  cor_cli::use_readable_number_checks(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const cor::UsageError& e) {
    std::fprintf(stderr, "cor: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cor: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

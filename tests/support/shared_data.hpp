#pragma once
// Files of ../shared beside the repository (real recordings that may not be copied into it). A test
// that needs one skips when it is absent on a developer's machine, and fails under CI=true, where the
// file is meant to be there: a missing file must not pass as a skipped check.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace cor::test {

inline std::filesystem::path shared_file(const std::string& relative) {
  return std::filesystem::path(COR_SOURCE_DIR) / ".." / "shared" / relative;
}

inline bool under_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

}  // namespace cor::test

// In a TEST body: returns (skipping, or failing under CI=true) when the shared file is absent.
#define COR_REQUIRE_SHARED_FILE(path)                                                                 \
  do {                                                                                                \
    if (!std::filesystem::exists(path)) {                                                             \
      if (cor::test::under_ci()) FAIL() << (path) << " is missing (CI=true: the shared data must be there)"; \
      GTEST_SKIP() << (path) << " is not here";                                                       \
    }                                                                                                 \
  } while (0)

#pragma once
// Scratch paths for tests. CTest runs each test in its own process, several at once, so every path
// carries the process id: two tests never share (or delete) each other's files.
#include <unistd.h>

#include <filesystem>
#include <string>

namespace cor::test {

inline std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("cor_test_" + std::to_string(getpid()) + "_" + name);
}

// An empty directory of that name.
inline std::filesystem::path fresh_dir(const std::string& name) {
  auto dir = temp_path(name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace cor::test

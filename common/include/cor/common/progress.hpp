#pragma once
// Progress for long runs on a terminal: done/total, rate and time left, redrawn at most a few times a
// second on stderr. Silent when stderr is not a terminal or when disabled (--quiet).
#include <chrono>
#include <cstddef>
#include <string>

namespace cor {

class Progress {
 public:
  Progress(std::string label, size_t total, bool enabled = true, std::string unit = "frames");
  ~Progress();
  void update(size_t done);
  void finish();

 private:
  std::string label_, unit_;
  size_t total_;
  bool active_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

bool stderr_is_terminal();

}  // namespace cor

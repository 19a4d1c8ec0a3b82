#include "cor/common/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace cor {

bool stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, size_t total, bool enabled, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      active_(enabled && stderr_is_terminal()),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(size_t done) {
  if (!active_ || finished_) return;
  auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_draw_ < std::chrono::milliseconds(200)) return;
  last_draw_ = now;
  double elapsed = std::chrono::duration<double>(now - start_).count();
  double rate = elapsed > 0 ? done / elapsed : 0.0;
  double left = rate > 0 ? (total_ - std::min(done, total_)) / rate : 0.0;
  std::fprintf(stderr, "\r%s: %zu/%zu %s, %.0f %s/s, %.0f s left   ", label_.c_str(), done, total_, unit_.c_str(),
               rate, unit_.c_str(), left);
  std::fflush(stderr);
}

void Progress::finish() {
  if (!active_ || finished_) return;
  finished_ = true;
  std::fprintf(stderr, "\r\033[K");
  std::fflush(stderr);
}

}  // namespace cor

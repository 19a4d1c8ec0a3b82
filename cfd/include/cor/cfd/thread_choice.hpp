#pragma once
// One thread or all for a piece of work repeated many times (a pressure solve, a deposit), chosen by timing
// both now and then: on the 2-core machine shared with other jobs every barrier of a 2-thread loop can wait
// for a descheduled partner, and one thread is then 2-35x faster than two (bench_cfd_gas_step and
// bench_cfd_coupling under load 5-6), while on a quiet machine two threads win. The DEM's run loop does the
// same per step (dem/src/run.cpp). The work must give the same result on any thread count, so that the
// choice, which depends on timing, never changes a result.
//
// A probe runs kProbe calls on one thread, then up to kProbe on all; all threads are kept when they took
// under kRequiredGain of the one-thread time (asymmetric: a wrong "all" under load costs up to 35x, a
// wrong "one" at most 2x). The next probe comes after a window of calls that doubles, up to kMaxWindow,
// while the choice stays the same.
#include <algorithm>
#include <chrono>

namespace cor::cfd {

class ThreadChoice {
 public:
  // requested > 0: always that many (no probing); 0: choose between 1 and `all`.
  ThreadChoice(int requested, int all) : fixed_(requested > 0 || all <= 1), all_(requested > 0 ? requested : all) {}

  // Threads for the next call; call done() after it.
  int begin() {
    if (fixed_) return all_;
    start_ = Clock::now();
    const long phase = calls_ - probe_start_;
    if (phase < 0) return many_ ? all_ : 1;
    return phase < kProbe ? 1 : all_;
  }

  void done() {
    if (fixed_) return;
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    const long phase = calls_++ - probe_start_;
    if (phase < 0) return;
    if (phase < kProbe) {
      one_s_ = (phase == 0 ? 0 : one_s_) + seconds;
      many_s_ = 0;
    } else {
      many_s_ += seconds;
      // Give up as soon as all threads cannot win any more.
      if (many_s_ > kRequiredGain * one_s_) decide(false);
      else if (phase == 2 * kProbe - 1) decide(true);
    }
  }

  int all() const { return all_; }

 private:
  using Clock = std::chrono::steady_clock;
  void decide(bool many) {
    window_ = many == many_ ? std::min(2 * window_, kMaxWindow) : kMinWindow;
    many_ = many;
    probe_start_ = calls_ + window_;
  }

  static constexpr long kProbe = 4, kMinWindow = 100, kMaxWindow = 1600;
  static constexpr double kRequiredGain = 0.8;
  bool fixed_;
  int all_;
  bool many_ = false;
  long calls_ = 0, probe_start_ = 0, window_ = kMinWindow;
  double one_s_ = 0, many_s_ = 0;
  Clock::time_point start_;
};

}  // namespace cor::cfd

#pragma once
// A barrier for the DEM's step team: spins for a while (on an idle machine the partner arrives within
// microseconds), then sleeps on the futex behind std::atomic::wait, so that on a machine shared with other
// work a waiting thread gives its core to whoever can use it instead of spinning away its time slice
// (OpenMP's default barrier spins for up to ~0.3 ms before it sleeps).
#include <atomic>
#include <cstdint>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace cor::dem {

class TeamBarrier {
 public:
  explicit TeamBarrier(int threads) : threads_(threads) {}
  TeamBarrier(const TeamBarrier&) = delete;
  TeamBarrier& operator=(const TeamBarrier&) = delete;

  // Sequentially consistent throughout: the last arrival's "store generation, then look for sleepers"
  // and a sleeper's "announce, then look at the generation" must not both miss each other.
  void wait() {
    const std::uint32_t generation = generation_.load();
    if (arrived_.fetch_add(1) == threads_ - 1) {
      arrived_.store(0);
      generation_.store(generation + 1);
      if (sleepers_.load() > 0) generation_.notify_all();
      return;
    }
    for (int spin = 0; spin < kSpins; ++spin) {
      if (generation_.load() != generation) return;
      pause();
    }
    sleepers_.fetch_add(1);
    while (generation_.load() == generation) generation_.wait(generation);
    sleepers_.fetch_sub(1);
  }

 private:
  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
  }
  // About 200 microseconds of pauses (one is ~20 ns on the development machine): longer than a step
  // phase's usual arrival spread (a futex sleep and wake-up costs tens of microseconds, which with three
  // barriers per step made 2 threads only 1.2x faster than one on the quiet machine; with 20 us of spinning
  // it was 1.2x, with 200 us 1.5-1.9x), far shorter than a scheduler time slice.
  static constexpr int kSpins = 10000;
  const int threads_;
  alignas(64) std::atomic<int> arrived_{0};
  alignas(64) std::atomic<std::uint32_t> generation_{0};
  std::atomic<int> sleepers_{0};
};

}  // namespace cor::dem

#pragma once
// The DEM's parallel pair machinery: one OpenMP team for a whole run, its barrier and per-thread flags and
// errors, the partition of the particles among the threads (balanced by cost), and the spill buffers that
// let every thread add its pairs' forces without races. Each thread owns a contiguous range of particles
// for the own-particle phases and a range of pair rows for the pair phase; forces on particles past its
// rows go to its spill buffer (index k - pair_end(t), up to spill_end(t)), which the particles' own-phase
// threads add and clear.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <vector>

#include "cor/dem/contact.hpp"
#include "cor/dem/vec3.hpp"
#include "team_barrier.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace cor::dem {

inline int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

class PairTeam {
 public:
  // The flags a thread raises in a step.
  static constexpr int kRebuild = 0, kLeft = 1, kNonFinite = 2, kFailed = 3;

  explicit PairTeam(int threads);

  int threads() const { return threads_; }
  int max_threads() const { return max_threads_; }
  // 1..max_threads(); the caller partitions again when it returns true (the count changed).
  bool set_threads(int threads);

  // Runs work(thread) on every thread of a team of threads() (serially for one); false when the runtime
  // gave fewer threads (the count is then reduced, nothing was run, and the caller partitions again).
  template <typename Work> bool run(Work&& work);
  void barrier() const {
    if (threads_ > 1) barrier_->wait();
  }

  // A step's flags: two sets per thread, used by alternate steps (slot = the step's number mod 2), so that
  // a thread may raise the next step's flags while a slower one still reads this step's: a step needs no
  // barrier after its flags are read. begin_step(thread, step) clears the thread's set of that step and
  // makes it current for flag(); any_flag reads the current set of the calling thread's step.
  void begin_step(int thread, long step) {
    const int slot = static_cast<int>(step & 1);
    int* line = &flags_[static_cast<size_t>(thread * kFlagStride)];
    line[kSlot] = slot;
    for (int which = 0; which < kFlags; ++which) line[slot * kFlags + which] = 0;
  }
  int& flag(int thread, int which) {
    int* line = &flags_[static_cast<size_t>(thread * kFlagStride)];
    return line[line[kSlot] * kFlags + which];
  }
  bool any_flag(int which) const;
  // Exceptions must not cross the parallel region: the current one is kept (the thread's first) and
  // rethrown by the calling thread after it.
  void keep_current_exception(int thread);
  void rethrow_errors();

  // Shares of the own-particle pass (a wall contact costs about five particles' kicks) and of the pair
  // rows (row_start/second/history: the neighbour list in CSR form), after every rebuild and change of
  // the thread count.
  void partition(size_t n, const size_t* row_start, const int* second, const std::uint8_t* touching,
                 const std::uint32_t* wall_touching);
  size_t own_begin(int thread) const { return own_part_[static_cast<size_t>(thread)]; }
  size_t pair_begin(int thread) const { return part_[static_cast<size_t>(thread)]; }
  Vec3* spill_force(int thread) { return spill_force_[static_cast<size_t>(thread)].data(); }
  Vec3* spill_torque(int thread) { return spill_torque_[static_cast<size_t>(thread)].data(); }
  // The pair forces the threads put past their pair ranges, added to this thread's own particles and
  // cleared.
  void add_spilled_forces(int thread, Vec3* force, Vec3* torque);

 private:
  static constexpr int kFlags = 4;
  static constexpr int kSlot = 2 * kFlags;  // where a thread's line keeps its current set
  static constexpr int kFlagStride = 16;    // one cache line per thread's flags
  std::vector<size_t> part_, own_part_, spill_end_;
  std::vector<std::vector<Vec3>> spill_force_, spill_torque_;
  std::vector<std::exception_ptr> errors_;
  std::vector<int> flags_;
  TeamBarrier* barrier_ = nullptr;  // the running team's, during run()
  int threads_ = 1, max_threads_ = 1;
};

template <typename Work>
bool PairTeam::run(Work&& work) {
  if (threads_ == 1) {
    work(0);
    return true;
  }
  // One team for a whole run: a step's only synchronisation is its barriers (a team per step, or per
  // loop, would cost more than a small system's whole step).
  int team = threads_;
  TeamBarrier barrier(threads_);
  barrier_ = &barrier;
#pragma omp parallel num_threads(threads_)
  {
#ifdef _OPENMP
#pragma omp single
    team = omp_get_num_threads();  // the runtime may give fewer threads than asked for
#endif
    if (team == threads_) work(thread_index());
  }
  barrier_ = nullptr;
  if (team == threads_) return true;
  max_threads_ = threads_ = std::max(1, team);
  return false;
}

}  // namespace cor::dem

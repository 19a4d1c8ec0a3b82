#include "pair_team.hpp"

#include <algorithm>
#include <bit>

namespace cor::dem {

PairTeam::PairTeam(int threads) : threads_(std::max(1, threads)), max_threads_(threads_) {
  spill_force_.resize(static_cast<size_t>(max_threads_));
  spill_torque_.resize(static_cast<size_t>(max_threads_));
  errors_.assign(static_cast<size_t>(max_threads_), nullptr);
  flags_.assign(static_cast<size_t>(max_threads_ * kFlagStride), 0);
}

bool PairTeam::set_threads(int threads) {
  const int clamped = std::clamp(threads, 1, max_threads_);
  if (clamped == threads_) return false;
  threads_ = clamped;
  return true;
}

bool PairTeam::any_flag(int which) const {
  const int slot = flags_[static_cast<size_t>(thread_index() * kFlagStride + kSlot)];
  for (int t = 0; t < threads_; ++t)
    if (flags_[static_cast<size_t>(t * kFlagStride + slot * kFlags + which)]) return true;
  return false;
}

void PairTeam::keep_current_exception(int thread) {
  if (!errors_[static_cast<size_t>(thread)]) errors_[static_cast<size_t>(thread)] = std::current_exception();
}

void PairTeam::rethrow_errors() {
  for (std::exception_ptr& error : errors_)
    if (error) {
      std::exception_ptr first = error;
      std::fill(errors_.begin(), errors_.end(), nullptr);
      std::rethrow_exception(first);
    }
}

void PairTeam::partition(size_t n, const size_t* row, const int* second, const std::uint8_t* touching,
                         const std::uint32_t* wall_touching) {
  part_.assign(static_cast<size_t>(threads_) + 1, n);
  part_[0] = 0;
  own_part_ = part_;
  spill_end_.assign(static_cast<size_t>(threads_), n);
  if (threads_ == 1 || n == 0) return;
  auto share = [&](std::vector<size_t>& bounds, const std::vector<double>& cumulative) {
    for (int t = 1; t < threads_; ++t) {
      const double target = cumulative[n] * t / threads_;
      bounds[t] = static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), target) - cumulative.begin());
      bounds[t] = std::clamp(bounds[t], bounds[t - 1], n);
    }
  };
  constexpr double kWallContactWeight = 5;
  std::vector<double> own_cumulative(n + 1, 0);
  for (size_t i = 0; i < n; ++i)
    own_cumulative[i + 1] = own_cumulative[i] + 1 + kWallContactWeight * std::popcount(wall_touching[i]);
  share(own_part_, own_cumulative);
  // A row's cost: a little per row, its listed pairs, and about ten times more for those in contact now
  // (they mostly still are until the next rebuild).
  constexpr double kParticleWeight = 1, kContactWeight = 10;
  std::vector<double> cumulative(n + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    double w = kParticleWeight + static_cast<double>(row[i + 1] - row[i]);
    for (size_t p = row[i]; p < row[i + 1]; ++p) w += touching[p] ? kContactWeight : 0;
    cumulative[i + 1] = cumulative[i] + w;
  }
  share(part_, cumulative);
  for (int t = 0; t < threads_; ++t) {
    const size_t end = part_[t + 1];
    size_t reach = end;
    for (size_t i = part_[t]; i < end; ++i)  // rows are sorted: the last pair of a row has its largest j
      if (row[i + 1] > row[i]) reach = std::max(reach, static_cast<size_t>(second[row[i + 1] - 1]) + 1);
    spill_end_[t] = reach;
    // Entries in use are zero (add_spilled_forces clears what it adds), so resizing keeps them zero.
    spill_force_[t].resize(reach - end);
    spill_torque_[t].resize(reach - end);
  }
}

void PairTeam::add_spilled_forces(int thread, Vec3* force, Vec3* torque) {
  const size_t begin = own_begin(thread), end = own_begin(thread + 1);
  for (int u = 0; u < threads_; ++u) {
    const size_t base = part_[u + 1], lo = std::max(begin, base), hi = std::min(end, spill_end_[u]);
    Vec3* spill_force = spill_force_[u].data();
    Vec3* spill_torque = spill_torque_[u].data();
    for (size_t k = lo; k < hi; ++k) {
      force[k] += spill_force[k - base];
      torque[k] += spill_torque[k - base];
      spill_force[k - base] = spill_torque[k - base] = Vec3{};
    }
  }
}

}  // namespace cor::dem

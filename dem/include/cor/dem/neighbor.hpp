#pragma once
// Verlet neighbour list with a skin, built from a linked-cell grid. Pairs (i < j) closer than
// r_i + r_j + skin are listed once, grouped by i; each pair in contact carries its contact history, which a
// rebuild hands over to the same pair in the new list (so tangential springs and the e fixed at first overlap
// survive rebuilds). The build runs on all threads: each builds the rows of its own range of particles.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "cor/dem/contact.hpp"
#include "cor/dem/vec3.hpp"

namespace cor::dem {

class NeighborList {
 public:
  NeighborList();
  ~NeighborList();
  NeighborList(NeighborList&&) noexcept;
  NeighborList& operator=(NeighborList&&) noexcept;

  // new_to_old (optional): for each particle its index in the previous build, when particles were
  // removed since; the surviving pairs keep their history.
  void build(const std::vector<Vec3>& positions, const std::vector<double>& radii, double skin_m, int threads,
             const std::vector<int>* new_to_old = nullptr);
  // The same, called by each of `threads` threads of a team (thread = 0..threads-1); `barrier` waits for all
  // of them (the caller's barrier: an OpenMP one, or the DEM's own spin-then-sleep barrier).
  void build_in_team(const std::vector<Vec3>& positions, const std::vector<double>& radii, double skin_m,
                     const std::vector<int>* new_to_old, int thread, int threads,
                     const std::function<void()>& barrier);

  size_t size() const { return first_.size(); }
  int first(size_t pair) const { return first_[pair]; }
  int second(size_t pair) const { return second_[pair]; }
  // A pair's contact history, meaningful only while touching(pair): entries are not cleared between
  // contacts (a new contact's first step sets all of it), so that a build writes only the handed-over ones.
  ContactHistory& history(size_t pair) { return history_[pair]; }
  const ContactHistory& history(size_t pair) const { return history_[pair]; }
  bool touching(size_t pair) const { return touching_[pair] != 0; }
  // Raw arrays for the force loop.
  const int* first_data() const { return first_.data(); }
  const int* second_data() const { return second_.data(); }
  ContactHistory* history_data() { return history_.data(); }
  // Per pair, 1 while the pair is in contact (its history is live): the force loop sets and clears it. A
  // build hands each touching pair's history over to the same pair in the new list.
  std::uint8_t* touching_data() { return touching_.data(); }
  const std::uint8_t* touching_data() const { return touching_.data(); }
  // The pairs of particle i (its row) are [row_start_data()[i], row_start_data()[i + 1]), sorted by j.
  const size_t* row_start_data() const { return row_start_.data(); }
  long builds() const { return builds_; }

 private:
  struct Grid;
  void bin(const std::vector<Vec3>& positions, double cell_size, Grid& grid) const;
  const ContactHistory* previous_history(int old_i, int old_j) const;

  std::vector<int> first_, second_;
  std::vector<ContactHistory> history_;
  std::vector<std::uint8_t> touching_;
  std::vector<size_t> row_start_;  // pairs of particle i: [row_start_[i], row_start_[i+1])
  // The previous build, kept only while the new one takes over its history.
  std::vector<int> old_second_;
  std::vector<ContactHistory> old_history_;
  std::vector<std::uint8_t> old_touching_;
  std::vector<size_t> old_row_start_;
  std::vector<std::vector<int>> local_first_, local_second_;
  std::vector<size_t> offset_;
  std::unique_ptr<Grid> grid_;
  long builds_ = 0;
};

}  // namespace cor::dem

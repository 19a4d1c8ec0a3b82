#include "cor/dem/neighbor.hpp"

#include <algorithm>
#include <functional>
#include <cmath>
#include <memory>
#include <numeric>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace cor::dem {

struct NeighborList::Grid {
  Vec3 lo;
  double inv_cell = 1;
  int nx = 1, ny = 1, nz = 1;
  std::vector<int> cell_of;       // per particle
  std::vector<size_t> cell_start;  // counting-sort offsets, size cells + 1
  std::vector<int> sorted;         // particle indices ordered by cell

  int clamp_index(double coordinate, double lo_coordinate, int n) const {
    const int c = static_cast<int>((coordinate - lo_coordinate) * inv_cell);
    return std::clamp(c, 0, n - 1);
  }
};

namespace {
// Keeps the grid at most a few cells per particle when particles are spread far apart.
constexpr double kMaxCellsPerParticle = 8;
}  // namespace

void NeighborList::bin(const std::vector<Vec3>& x, double cell_size, Grid& grid) const {
  Vec3 lo = x.empty() ? Vec3{} : x[0], hi = lo;
  for (const Vec3& p : x) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  const Vec3 extent = hi - lo;
  const double max_cells = kMaxCellsPerParticle * static_cast<double>(x.size()) + 27;
  double volume_cells = 0;
  do {
    grid.nx = std::max(1, static_cast<int>(extent.x / cell_size));
    grid.ny = std::max(1, static_cast<int>(extent.y / cell_size));
    grid.nz = std::max(1, static_cast<int>(extent.z / cell_size));
    volume_cells = double(grid.nx) * grid.ny * grid.nz;
    cell_size *= 1.5;
  } while (volume_cells > max_cells);
  grid.lo = lo;
  // Cells are at least the cut-off wide: extent / n >= cell_size.
  grid.inv_cell = 1.0 / std::max({extent.x / grid.nx, extent.y / grid.ny, extent.z / grid.nz, 1e-300});
  const size_t cells = static_cast<size_t>(volume_cells);
  grid.cell_of.resize(x.size());
  grid.cell_start.assign(cells + 1, 0);
  for (size_t i = 0; i < x.size(); ++i) {
    const int cx = grid.clamp_index(x[i].x, lo.x, grid.nx), cy = grid.clamp_index(x[i].y, lo.y, grid.ny),
              cz = grid.clamp_index(x[i].z, lo.z, grid.nz);
    grid.cell_of[i] = (cz * grid.ny + cy) * grid.nx + cx;
    ++grid.cell_start[grid.cell_of[i] + 1];
  }
  std::partial_sum(grid.cell_start.begin(), grid.cell_start.end(), grid.cell_start.begin());
  grid.sorted.resize(x.size());
  std::vector<size_t> fill(grid.cell_start.begin(), grid.cell_start.end() - 1);
  for (size_t i = 0; i < x.size(); ++i) grid.sorted[fill[grid.cell_of[i]]++] = static_cast<int>(i);
}

const ContactHistory* NeighborList::previous_history(int old_i, int old_j) const {
  if (old_i < 0 || old_j < 0 || static_cast<size_t>(old_i) + 1 >= old_row_start_.size()) return nullptr;
  for (size_t p = old_row_start_[old_i]; p < old_row_start_[old_i + 1]; ++p)
    if (old_second_[p] == old_j) return old_touching_[p] ? &old_history_[p] : nullptr;
  return nullptr;
}

void NeighborList::build(const std::vector<Vec3>& x, const std::vector<double>& radii, double skin_m, int threads,
                         const std::vector<int>* new_to_old) {
  if (threads > 1) {
#pragma omp parallel num_threads(threads)
    {
#ifdef _OPENMP
      const int t = omp_get_thread_num(), team = omp_get_num_threads();
#else
      const int t = 0, team = 1;
#endif
      build_in_team(x, radii, skin_m, new_to_old, t, team, [] {
#pragma omp barrier
      });
    }
  } else {
    build_in_team(x, radii, skin_m, new_to_old, 0, 1, [] {});
  }
}

void NeighborList::build_in_team(const std::vector<Vec3>& x, const std::vector<double>& radii, double skin_m,
                                 const std::vector<int>* new_to_old, int t, int nthreads,
                                 const std::function<void()>& barrier) {
  if (t == 0) {
    old_second_.swap(second_);
    old_history_.swap(history_);
    old_touching_.swap(touching_);
    old_row_start_.swap(row_start_);
    const double r_max = radii.empty() ? 0 : *std::max_element(radii.begin(), radii.end());
    bin(x, 2 * r_max + skin_m, *grid_);
    // Per-thread rows, kept between builds so that their capacity is reused.
    local_first_.resize(nthreads);
    local_second_.resize(nthreads);
    offset_.assign(nthreads + 1, 0);
    row_start_.assign(x.size() + 1, 0);
  }
  barrier();
  const Grid& grid = *grid_;
  const int n = static_cast<int>(x.size());
  // Contiguous particle ranges per thread keep each row's pairs together and in order of i.
  const int begin = static_cast<int>(static_cast<long>(n) * t / nthreads);
  const int end = static_cast<int>(static_cast<long>(n) * (t + 1) / nthreads);
  auto& firsts = local_first_[t];
  auto& seconds = local_second_[t];
  firsts.clear();
  seconds.clear();
  for (int i = begin; i < end; ++i) {
    const int c = grid.cell_of[i];
    const int cx = c % grid.nx, cy = (c / grid.nx) % grid.ny, cz = c / (grid.nx * grid.ny);
    const size_t row_begin = seconds.size();
    for (int dz = -1; dz <= 1; ++dz) {
      const int z = cz + dz;
      if (z < 0 || z >= grid.nz) continue;
      for (int dy = -1; dy <= 1; ++dy) {
        const int y = cy + dy;
        if (y < 0 || y >= grid.ny) continue;
        for (int dx = -1; dx <= 1; ++dx) {
          const int xc = cx + dx;
          if (xc < 0 || xc >= grid.nx) continue;
          const int cell = (z * grid.ny + y) * grid.nx + xc;
          for (size_t s = grid.cell_start[cell]; s < grid.cell_start[cell + 1]; ++s) {
            const int j = grid.sorted[s];
            if (j <= i) continue;
            const double cut = radii[i] + radii[j] + skin_m;
            if (norm2(x[i] - x[j]) < cut * cut) seconds.push_back(j);
          }
        }
      }
    }
    // Sorted rows make the pair order independent of the grid, so results do not depend on binning.
    std::sort(seconds.begin() + static_cast<long>(row_begin), seconds.end());
    firsts.resize(seconds.size(), i);
    row_start_[i + 1] = seconds.size();  // local count for now
  }
  barrier();
  if (t == 0) {
    for (int k = 0; k < nthreads; ++k) offset_[k + 1] = offset_[k] + local_second_[k].size();
    first_.resize(offset_[nthreads]);
    second_.resize(offset_[nthreads]);
    // Histories are written only for the touching pairs handed over (zero-filling them all cost more
    // than the rest of a build); the storage only grows.
    if (history_.size() < offset_[nthreads]) history_.resize(offset_[nthreads]);
    touching_.assign(offset_[nthreads], 0);
  }
  barrier();
  for (int i = begin; i < end; ++i) row_start_[i + 1] += offset_[t];
  std::copy(firsts.begin(), firsts.end(), first_.begin() + static_cast<long>(offset_[t]));
  std::copy(seconds.begin(), seconds.end(), second_.begin() + static_cast<long>(offset_[t]));
  for (size_t p = offset_[t]; p < offset_[t + 1]; ++p) {
    const int i = first_[p], j = second_[p];
    const int old_i = new_to_old ? (*new_to_old)[i] : i;
    const int old_j = new_to_old ? (*new_to_old)[j] : j;
    if (const ContactHistory* h = previous_history(old_i, old_j)) {
      history_[p] = *h;
      touching_[p] = 1;
    }
  }
  barrier();
  if (t == 0) {
    old_second_.clear();
    old_touching_.clear();
    old_row_start_.clear();
    ++builds_;
  }
  barrier();
}

NeighborList::NeighborList() : grid_(std::make_unique<Grid>()) {}
NeighborList::~NeighborList() = default;
NeighborList::NeighborList(NeighborList&&) noexcept = default;
NeighborList& NeighborList::operator=(NeighborList&&) noexcept = default;

}  // namespace cor::dem

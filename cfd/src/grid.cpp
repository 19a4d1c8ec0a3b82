#include "cor/cfd/grid.hpp"

#include <string>

#include "cor/common/error.hpp"

namespace cor::cfd {

Grid::Grid(const GridSpec& spec) : n_(spec.cells) {
  static constexpr const char* kAxis = "xyz";
  for (int a = 0; a < 3; ++a) {
    if (n_[a] < 1)
      throw Error(std::string("grid: cells along ") + kAxis[a] + " must be >= 1, got " + std::to_string(n_[a]));
    const double length = spec.hi[a] - spec.lo[a];
    if (!(length > 0))
      throw Error(std::string("grid: the box is empty along ") + kAxis[a] + " (hi must exceed lo)");
    lo_[a] = spec.lo[a];
    h_[a] = length / n_[a];
  }
}

size_t Grid::face_count(int axis) const {
  const Index3 d = face_dims(axis);
  return static_cast<size_t>(d[0]) * d[1] * d[2];
}

bool Grid::contains(const Vec3& x) const {
  for (int a = 0; a < 3; ++a)
    if (!(x[a] >= lo(a) && x[a] <= hi(a))) return false;
  return true;
}

FaceField::FaceField(const Grid& grid, double value) {
  for (int a = 0; a < 3; ++a) component[a].assign(grid.face_count(a), value);
}

}  // namespace cor::cfd

#pragma once
// A uniform Cartesian grid on an axis-aligned box, with the staggered (MAC) layout: scalars (pressure,
// void fraction) at cell centres, velocity component a on the faces normal to axis a. Axis 2 (z) is
// vertical, as in the DEM (gravity -z): the bottom face carries the inlets, the top face is the outlet.
#include <array>
#include <cstddef>
#include <vector>

namespace cor::cfd {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  double operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
  double& operator[](int a) { return a == 0 ? x : (a == 1 ? y : z); }
};

using Index3 = std::array<int, 3>;

struct GridSpec {
  Index3 cells{0, 0, 0};
  Vec3 lo, hi;
};

class Grid {
 public:
  // Throws cor::Error when a count is below 1 or the box is empty.
  explicit Grid(const GridSpec& spec);

  int n(int axis) const { return n_[axis]; }
  double h(int axis) const { return h_[axis]; }
  double lo(int axis) const { return lo_[axis]; }
  double hi(int axis) const { return lo_[axis] + n_[axis] * h_[axis]; }
  double cell_volume() const { return h_[0] * h_[1] * h_[2]; }
  // Area of a face normal to `axis`.
  double face_area(int axis) const { return cell_volume() / h_[axis]; }
  size_t cell_count() const { return static_cast<size_t>(n_[0]) * n_[1] * n_[2]; }

  size_t cell(int i, int j, int k) const { return (static_cast<size_t>(k) * n_[1] + j) * n_[0] + i; }
  size_t cell(const Index3& c) const { return cell(c[0], c[1], c[2]); }
  double cell_centre(int axis, int index) const { return lo_[axis] + (index + 0.5) * h_[axis]; }

  // Faces normal to `axis`: n(axis) + 1 along it, n along the others.
  Index3 face_dims(int axis) const {
    Index3 d = n_;
    ++d[axis];
    return d;
  }
  size_t face_count(int axis) const;
  size_t face(int axis, const Index3& f) const {
    const Index3 d = face_dims(axis);
    return (static_cast<size_t>(f[2]) * d[1] + f[1]) * d[0] + f[0];
  }
  // Position of face `f` of `axis` along `along`.
  double face_coordinate(int axis, const Index3& f, int along) const {
    return along == axis ? lo_[along] + f[along] * h_[along] : cell_centre(along, f[along]);
  }
  bool contains(const Vec3& x) const;

 private:
  Index3 n_;
  std::array<double, 3> h_, lo_;
};

// One scalar per face of each axis: the staggered velocity field (or any face quantity).
struct FaceField {
  std::array<std::vector<double>, 3> component;
  explicit FaceField(const Grid& grid, double value = 0);
};

}  // namespace cor::cfd

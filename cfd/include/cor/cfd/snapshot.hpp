#pragma once
// HDF5 + XDMF snapshots of a coupled run, for ParaView (open DIR/snapshots.xdmf) or h5py.
//
// Each snapshot is one file DIR/snapshots/snapshot_NNNNN.h5 (written atomically) holding both phases at one
// instant:
//   /gas/void_fraction, /gas/pressure, /gas/beta      [nz][ny][nx]     at cell centres
//   /gas/velocity                                     [nz][ny][nx][3]  interstitial, (x, y, z) components
//   /gas/origin, /gas/spacing (x, y, z; m), /gas/cells (nx, ny, nz)
//   /particles/position, velocity, angular_velocity, drag_force   [N][3]
//   /particles/radius, void_fraction                              [N]
//   /particles/connectivity                                       [N]  0 .. N-1 (int64, for XDMF)
//   root attributes: time_s (coupled time), dem_time_s (DEM clock, settling included), format, program.
// The cell arrays are stored in Grid::cell order (x fastest), which is C order [k][j][i]: XDMF's and
// HDF5's slowest-first dimension order lists them as z y x. beta (the gas-particle exchange coefficient,
// kg/(m^3 s)), the drag force and the void fraction each particle sees are those the next coupled step
// applies (a fresh deposit of the current positions).
//
// DIR/snapshots.xdmf (rewritten atomically after every snapshot, so a run that fails leaves a valid index
// of the snapshots written so far) is a temporal collection; each instant is a spatial collection of a
// 3DCoRectMesh (the gas: cell-centred attributes) and a Polyvertex grid (the particles).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cor/cfd/coupled.hpp"

namespace cor::cfd {

// One array of a snapshot: its name in the file's group, values per cell or particle, SI units.
struct SnapshotField {
  std::string name;
  int components = 1;
  std::string units;
  std::vector<double> values;  // components per entry, interleaved
};

// Everything one snapshot file holds, captured from a coupled simulation.
struct SnapshotData {
  double time_s = 0, dem_time_s = 0;
  Index3 cells{0, 0, 0};
  Vec3 origin, spacing;
  size_t particles = 0;
  std::vector<SnapshotField> gas;        // per cell, Grid::cell order
  SnapshotField positions;               // per particle, 3 components
  std::vector<SnapshotField> particle;   // per particle
};

SnapshotData capture_snapshot(const CoupledSimulation& cpl);
void write_snapshot_file(const std::filesystem::path& path, const SnapshotData& data);

// One written snapshot as the XDMF index lists it.
struct SnapshotRecord {
  std::string file;  // relative to the XDMF file's folder
  double time_s = 0;
  size_t particles = 0;
};

// The XDMF text for these snapshots, all on the grid of `layout` (its fields name the arrays).
std::string snapshot_xdmf(const SnapshotData& layout, const std::vector<SnapshotRecord>& records);

// The snapshots of one run: the first call takes one, then one each time the coupled time has passed the
// next multiple of `every_s` (none: the first and last only); `take_last` adds the final state.
class SnapshotSeries {
 public:
  SnapshotSeries(std::filesystem::path out_dir, std::optional<double> every_s);
  void take_if_due(const CoupledSimulation& cpl);
  void take_last(const CoupledSimulation& cpl);
  const std::vector<SnapshotRecord>& records() const { return records_; }
  std::filesystem::path index_path() const { return out_dir_ / "snapshots.xdmf"; }

 private:
  void take(const CoupledSimulation& cpl);

  std::filesystem::path out_dir_;
  std::optional<double> every_s_;
  double next_time_s_ = 0;
  std::vector<SnapshotRecord> records_;
};

}  // namespace cor::cfd

#pragma once
// Run outputs: a time series (CSV), particle snapshots (one HDF5 file each, written atomically) and an
// XDMF index that ParaView opens as a time series of point clouds.
#include <filesystem>
#include <string>
#include <vector>

#include "cor/common/csv.hpp"
#include "cor/dem/simulation.hpp"

namespace cor::dem {

class SeriesRecorder {
 public:
  SeriesRecorder();
  void record(const Simulation& sim);
  void save(const std::filesystem::path& path) const { csv_.save(path); }
  double last_mean_z() const { return last_mean_z_; }
  double last_max_z() const { return last_max_z_; }

 private:
  CsvWriter csv_;
  double last_mean_z_ = 0, last_max_z_ = 0;
};

struct SnapshotIndexEntry {
  std::string file;  // relative to the XDMF file
  double time_s = 0;
  size_t particles = 0;
};

// Datasets: /position (N x 3, m), /velocity (N x 3, m/s), /angular_velocity (N x 3, rad/s), /radius (N, m),
// /id (N); attributes time_s and step on the root group.
void write_snapshot_hdf5(const std::filesystem::path& path, const Simulation& sim);
void write_xdmf(const std::filesystem::path& path, const std::vector<SnapshotIndexEntry>& snapshots);

}  // namespace cor::dem

#include "cor/dem/output.hpp"

#include <hdf5.h>

#include <algorithm>
#include <sstream>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/strings.hpp"

namespace cor::dem {

namespace {

// Closes an HDF5 handle when it goes out of scope, so that an error leaves no open file behind.
class H5Handle {
 public:
  H5Handle(hid_t id, herr_t (*close)(hid_t), const std::string& what) : id_(id), close_(close) {
    if (id_ < 0) throw Error("HDF5: cannot create " + what);
  }
  H5Handle(const H5Handle&) = delete;
  H5Handle& operator=(const H5Handle&) = delete;
  ~H5Handle() { close_(id_); }
  hid_t get() const { return id_; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

void write_dataset(hid_t file, const char* name, hid_t type, const void* data, std::vector<hsize_t> dims) {
  H5Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, name);
  H5Handle set(H5Dcreate2(file, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose, name);
  if (dims[0] > 0 && H5Dwrite(set.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    throw Error(std::string("HDF5: cannot write ") + name);
}

void write_attribute(hid_t file, const char* name, hid_t type, const void* value) {
  H5Handle space(H5Screate(H5S_SCALAR), H5Sclose, name);
  H5Handle attribute(H5Acreate2(file, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose, name);
  if (H5Awrite(attribute.get(), type, value) < 0) throw Error(std::string("HDF5: cannot write ") + name);
}

}  // namespace

SeriesRecorder::SeriesRecorder()
    : csv_({"time_s", "step", "particles", "kinetic_translational_J", "kinetic_rotational_J", "particle_contacts",
            "wall_contacts", "mean_z_m", "max_z_m", "removed"},
           {"cor dem run: time series; energies summed over all particles"}) {}

void SeriesRecorder::record(const Simulation& sim) {
  const Energies e = sim.energies();
  double sum_z = 0, max_z = -1e300;
  for (const Vec3& p : sim.positions()) sum_z += p.z, max_z = std::max(max_z, p.z);
  const size_t n = sim.size();
  last_mean_z_ = n ? sum_z / static_cast<double>(n) : 0;
  last_max_z_ = n ? max_z : 0;
  csv_.add_row({format_double(sim.time()), std::to_string(sim.steps()), std::to_string(n),
                format_double(e.translational_J), format_double(e.rotational_J), std::to_string(sim.particle_contacts()),
                std::to_string(sim.wall_contacts()), format_double(last_mean_z_), format_double(last_max_z_),
                std::to_string(sim.removed_particles())});
}

void write_snapshot_hdf5(const std::filesystem::path& path, const Simulation& sim) {
  write_atomic_with(path, [&](const std::filesystem::path& temporary) {
    H5Handle file(H5Fcreate(temporary.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, temporary.string());
    const hsize_t n = sim.size();
    // Vec3 is three contiguous doubles, so the arrays are N x 3 row-major as HDF5 expects.
    write_dataset(file.get(), "position", H5T_NATIVE_DOUBLE, sim.positions().data(), {n, 3});
    write_dataset(file.get(), "velocity", H5T_NATIVE_DOUBLE, sim.velocities().data(), {n, 3});
    write_dataset(file.get(), "angular_velocity", H5T_NATIVE_DOUBLE, sim.angular_velocities().data(), {n, 3});
    write_dataset(file.get(), "radius", H5T_NATIVE_DOUBLE, sim.radii().data(), {n});
    write_dataset(file.get(), "material", H5T_NATIVE_INT, sim.materials().data(), {n});
    const double time = sim.time();
    const long step = sim.steps();
    write_attribute(file.get(), "time_s", H5T_NATIVE_DOUBLE, &time);
    write_attribute(file.get(), "step", H5T_NATIVE_LONG, &step);
  });
}

void write_xdmf(const std::filesystem::path& path, const std::vector<SnapshotIndexEntry>& snapshots) {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
       "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const SnapshotIndexEntry& s : snapshots) {
    const std::string n = std::to_string(s.particles);
    auto item = [&](const std::string& set, const std::string& dims) {
      return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" + s.file +
             ":/" + set + "</DataItem>";
    };
    x << "   <Grid Name=\"" << s.file << "\" GridType=\"Uniform\">\n"
      << "    <Time Value=\"" << format_double(s.time_s) << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">" << item("position", n + " 3") << "</Geometry>\n"
      << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">" << item("velocity", n + " 3")
      << "</Attribute>\n"
      << "    <Attribute Name=\"angular_velocity\" AttributeType=\"Vector\" Center=\"Node\">"
      << item("angular_velocity", n + " 3") << "</Attribute>\n"
      << "    <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">" << item("radius", n) << "</Attribute>\n"
      << "   </Grid>\n";
  }
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  write_file_atomic(path, x.str());
}

}  // namespace cor::dem

// HDF5 + XDMF snapshots of the coupled run (gas fields and particles); layout in snapshot.hpp.
#include "cor/cfd/snapshot.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/hdf5.hpp"
#include "cor/common/strings.hpp"

namespace cor::cfd {

namespace {

static_assert(sizeof(dem::Vec3) == 3 * sizeof(double) && sizeof(Vec3) == 3 * sizeof(double),
              "the vector arrays are written as N x 3 doubles");

template <class V>
std::vector<double> flatten(const std::vector<V>& vectors) {
  std::vector<double> out;
  out.reserve(3 * vectors.size());
  for (const V& v : vectors) out.insert(out.end(), {v.x, v.y, v.z});
  return out;
}

std::vector<Vec3> to_cfd(const std::vector<dem::Vec3>& v) {
  std::vector<Vec3> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = {v[i].x, v[i].y, v[i].z};
  return out;
}

std::vector<double> cell_velocities(const GasSolver& gas) {
  const Grid& g = gas.grid();
  std::vector<double> out(3 * g.cell_count());
  for (int k = 0; k < g.n(2); ++k)
    for (int j = 0; j < g.n(1); ++j)
      for (int i = 0; i < g.n(0); ++i) {
        const Vec3 u = gas.cell_velocity({i, j, k});
        const size_t c = g.cell(i, j, k);
        out[3 * c] = u.x, out[3 * c + 1] = u.y, out[3 * c + 2] = u.z;
      }
  return out;
}

// The gas fields at cell centres and, from a fresh deposit of the current particles (the weights the next
// step uses), the exchange coefficient and what each particle feels.
void capture_fields(const CoupledSimulation& cpl, SnapshotData& d) {
  const dem::Simulation& dem = cpl.dem();
  const GasSolver& gas = cpl.gas();
  const std::vector<Vec3> x = to_cfd(dem.positions()), v = to_cfd(dem.velocities());
  const ParticleView view{x, v, dem.radii()};
  Coupling coupling = cpl.coupling();
  coupling.deposit(view);
  MomentumExchange exchange(gas.grid());
  const ParticleForces f = coupling.forces(view, gas, exchange);
  d.gas = {{"void_fraction", 1, "1", gas.void_fraction()},
           {"pressure", 1, "Pa", gas.pressure()},
           {"velocity", 3, "m/s", cell_velocities(gas)},
           {"beta", 1, "kg/(m^3 s)", exchange.beta}};
  d.positions = {"position", 3, "m", flatten(dem.positions())};
  d.particle = {{"velocity", 3, "m/s", flatten(dem.velocities())},
                {"angular_velocity", 3, "rad/s", flatten(dem.angular_velocities())},
                {"radius", 1, "m", dem.radii()},
                {"drag_force", 3, "N", flatten(f.drag)},
                {"void_fraction", 1, "1", f.void_fraction}};
}

// HDF5 refuses to write from a null buffer, which an empty vector may give; an empty selection reads
// nothing from a valid one.
template <class T>
const T* data_or_dummy(const std::vector<T>& v) {
  static constexpr T kDummy{};
  return v.empty() ? &kDummy : v.data();
}

void write_field(hid_t group, const SnapshotField& f, std::vector<hsize_t> dims) {
  if (f.components > 1) dims.push_back(static_cast<hsize_t>(f.components));
  h5::write_array(group, f.name, H5T_NATIVE_DOUBLE, data_or_dummy(f.values), dims);
  const h5::Handle set(H5Dopen2(group, f.name.c_str(), H5P_DEFAULT), H5Dclose, "open " + f.name);
  h5::write_string_attribute(set, "units", f.units);
}

std::vector<hsize_t> zyx(const Index3& cells) {
  return {static_cast<hsize_t>(cells[2]), static_cast<hsize_t>(cells[1]), static_cast<hsize_t>(cells[0])};
}

void write_gas_group(hid_t file, const SnapshotData& d) {
  const h5::Handle gas = h5::group(file, "gas");
  for (const SnapshotField& f : d.gas) write_field(gas, f, zyx(d.cells));
  h5::write_doubles(gas, "origin", {d.origin.x, d.origin.y, d.origin.z});
  h5::write_doubles(gas, "spacing", {d.spacing.x, d.spacing.y, d.spacing.z});
  h5::write_ints(gas, "cells", {d.cells[0], d.cells[1], d.cells[2]});
}

void write_particle_group(hid_t file, const SnapshotData& d) {
  const h5::Handle particles = h5::group(file, "particles");
  write_field(particles, d.positions, {d.particles});
  for (const SnapshotField& f : d.particle) write_field(particles, f, {d.particles});
  // XDMF's Polyvertex topology with one node per element: without this list the Xdmf3 readers make the
  // points but no vertex cells, so ParaView's surface view shows nothing.
  std::vector<long long> connectivity(d.particles);
  for (size_t i = 0; i < d.particles; ++i) connectivity[i] = static_cast<long long>(i);
  h5::write_array(particles, "connectivity", H5T_NATIVE_LLONG, data_or_dummy(connectivity), {d.particles});
}

// --- XDMF -----------------------------------------------------------------------------------------

std::string dimensions(std::vector<size_t> dims, int components) {
  if (components > 1) dims.push_back(static_cast<size_t>(components));
  std::string s;
  for (size_t n : dims) {
    if (!s.empty()) s += ' ';
    s += std::to_string(n);
  }
  return s;
}

std::string hdf_item(const std::string& file, const std::string& path, const std::string& dims,
                     const std::string& number_type = "Float") {
  return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + number_type + "\" Precision=\"8\" Format=\"HDF\">" +
         file + ":" + path + "</DataItem>";
}

std::string inline_item(const std::string& name, const Vec3& xyz) {
  // ORIGIN_DXDYDZ takes its six values in the same slowest-first (z, y, x) order as the dimensions.
  return "<DataItem Name=\"" + name + "\" Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">" +
         format_double(xyz.z) + " " + format_double(xyz.y) + " " + format_double(xyz.x) + "</DataItem>";
}

std::string attribute(const SnapshotField& f, const std::string& centre, const std::string& file,
                      const std::string& group, const std::vector<size_t>& dims) {
  return "<Attribute Name=\"" + f.name + "\" AttributeType=\"" + (f.components == 3 ? "Vector" : "Scalar") +
         "\" Center=\"" + centre + "\">" + hdf_item(file, "/" + group + "/" + f.name, dimensions(dims, f.components)) +
         "</Attribute>";
}

void gas_grid_xml(std::ostringstream& x, const SnapshotData& layout, const std::string& file) {
  const std::vector<size_t> cells = {static_cast<size_t>(layout.cells[2]), static_cast<size_t>(layout.cells[1]),
                                     static_cast<size_t>(layout.cells[0])};
  const std::vector<size_t> points = {cells[0] + 1, cells[1] + 1, cells[2] + 1};
  x << "    <Grid Name=\"gas\" GridType=\"Uniform\">\n"
    << "     <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"" << dimensions(points, 1) << "\"/>\n"
    << "     <Geometry GeometryType=\"ORIGIN_DXDYDZ\">" << inline_item("Origin", layout.origin)
    << inline_item("Spacing", layout.spacing) << "</Geometry>\n";
  for (const SnapshotField& f : layout.gas) x << "     " << attribute(f, "Cell", file, "gas", cells) << "\n";
  x << "    </Grid>\n";
}

void particle_grid_xml(std::ostringstream& x, const SnapshotData& layout, const SnapshotRecord& r) {
  const std::vector<size_t> n = {r.particles};
  x << "    <Grid Name=\"particles\" GridType=\"Uniform\">\n"
    << "     <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << r.particles << "\" NodesPerElement=\"1\">"
    << hdf_item(r.file, "/particles/connectivity", dimensions(n, 1), "Int") << "</Topology>\n"
    << "     <Geometry GeometryType=\"XYZ\">" << hdf_item(r.file, "/particles/position", dimensions(n, 3))
    << "</Geometry>\n";
  for (const SnapshotField& f : layout.particle) x << "     " << attribute(f, "Node", r.file, "particles", n) << "\n";
  x << "    </Grid>\n";
}

}  // namespace

SnapshotData capture_snapshot(const CoupledSimulation& cpl) {
  SnapshotData d;
  const Grid& g = cpl.gas().grid();
  d.time_s = cpl.time();
  d.dem_time_s = cpl.dem().time();
  d.cells = {g.n(0), g.n(1), g.n(2)};
  d.origin = {g.lo(0), g.lo(1), g.lo(2)};
  d.spacing = {g.h(0), g.h(1), g.h(2)};
  d.particles = cpl.dem().size();
  capture_fields(cpl, d);
  return d;
}

void write_snapshot_file(const std::filesystem::path& path, const SnapshotData& d) {
  h5::write_file(path, [&](hid_t file) {
    h5::write_provenance(file, "cor-cfd-snapshot");
    h5::write_double_attribute(file, "time_s", d.time_s);
    h5::write_double_attribute(file, "dem_time_s", d.dem_time_s);
    write_gas_group(file, d);
    write_particle_group(file, d);
  });
}

std::string snapshot_xdmf(const SnapshotData& layout, const std::vector<SnapshotRecord>& records) {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
       "  <Grid Name=\"cfd-dem\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const SnapshotRecord& r : records) {
    x << "   <Grid Name=\"" << r.file << "\" GridType=\"Collection\" CollectionType=\"Spatial\">\n"
      << "    <Time Value=\"" << format_double(r.time_s) << "\"/>\n";
    gas_grid_xml(x, layout, r.file);
    if (r.particles > 0) particle_grid_xml(x, layout, r);  // an empty point set upsets readers
    x << "   </Grid>\n";
  }
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  return x.str();
}

SnapshotSeries::SnapshotSeries(std::filesystem::path out_dir, std::optional<double> every_s)
    : out_dir_(std::move(out_dir)), every_s_(every_s) {
  if (every_s_ && !(*every_s_ > 0)) throw Error("snapshot interval must be > 0 s, got " + format_double(*every_s_));
}

void SnapshotSeries::take_if_due(const CoupledSimulation& cpl) {
  if (!records_.empty() && (!every_s_ || cpl.time() < next_time_s_)) return;
  take(cpl);
  // The next multiple of the interval after now; the slack absorbs the rounding of the summed time steps.
  if (every_s_) next_time_s_ = (std::floor(cpl.time() / *every_s_ + 1e-9) + 1) * *every_s_;
}

void SnapshotSeries::take_last(const CoupledSimulation& cpl) {
  if (records_.empty() || records_.back().time_s != cpl.time()) take(cpl);
}

void SnapshotSeries::take(const CoupledSimulation& cpl) {
  char name[32];
  std::snprintf(name, sizeof name, "snapshot_%05zu.h5", records_.size());
  const std::string file = std::string("snapshots/") + name;
  const SnapshotData data = capture_snapshot(cpl);
  ensure_directory(out_dir_ / "snapshots");
  write_snapshot_file(out_dir_ / file, data);
  records_.push_back({file, data.time_s, data.particles});
  write_file_atomic(index_path(), snapshot_xdmf(data, records_));
}

}  // namespace cor::cfd

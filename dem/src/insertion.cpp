#include "cor/dem/insertion.hpp"

#include <cmath>
#include <cstring>
#include <random>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"

namespace cor::dem {

namespace {

std::vector<double> axis_points(double a, double origin, double lo, double hi) {
  std::vector<double> values;
  const long first = static_cast<long>(std::floor(lo / a - origin)) - 1;
  const long last = static_cast<long>(std::ceil(hi / a - origin)) + 1;
  for (long i = first; i <= last; ++i) {
    const double c = static_cast<double>(i) * a + a * origin;
    if (c >= lo && c <= hi) values.push_back(c);
  }
  return values;
}

// Park & Miller's minimal standard generator (Schrage's factorisation avoids overflow).
class ParkMiller {
 public:
  explicit ParkMiller(std::int32_t seed) : seed_(seed) {}
  double uniform() {
    constexpr std::int32_t a = 16807, m = 2147483647, q = 127773, r = 2836;
    const std::int32_t k = seed_ / q;
    seed_ = a * (seed_ - k * q) - r * k;
    if (seed_ < 0) seed_ += m;
    return static_cast<double>(seed_) / m;
  }

 private:
  std::int32_t seed_;
};

// One-at-a-time hash (Jenkins) over bytes, each byte taken as a signed char the way LAMMPS's
// RanPark::reset reads them; the result seeds the generator for one atom.
std::uint32_t hash_bytes(std::uint32_t hash, const unsigned char* bytes, size_t n) {
  for (size_t k = 0; k < n; ++k) {
    hash += static_cast<std::uint32_t>(static_cast<std::int32_t>(static_cast<signed char>(bytes[k])));
    hash += hash << 10;
    hash ^= hash >> 6;
  }
  return hash;
}

ParkMiller generator_for_point(std::int32_t seed, const Vec3& point) {
  unsigned char bytes[sizeof(std::int32_t) + 3 * sizeof(double)];
  const double coordinates[3] = {point.x, point.y, point.z};
  std::memcpy(bytes, &seed, sizeof seed);
  std::memcpy(bytes + sizeof seed, coordinates, sizeof coordinates);
  std::uint32_t hash = hash_bytes(0, bytes, sizeof bytes);
  hash += hash << 3;
  hash ^= hash >> 11;
  hash += hash << 15;
  std::int32_t reseed = static_cast<std::int32_t>(hash & 0x7ffffff);
  ParkMiller generator(reseed == 0 ? 1 : reseed);
  for (int warm_up = 0; warm_up < 5; ++warm_up) generator.uniform();
  return generator;
}

}  // namespace

std::vector<Vec3> lattice_points(const LatticeSpec& s) {
  if (!(s.spacing_m > 0) || !std::isfinite(s.spacing_m)) throw Error("lattice spacing must be > 0");
  const auto xs = axis_points(s.spacing_m, s.origin_fraction.x, s.region_lo.x, s.region_hi.x);
  const auto ys = axis_points(s.spacing_m, s.origin_fraction.y, s.region_lo.y, s.region_hi.y);
  const auto zs = axis_points(s.spacing_m, s.origin_fraction.z, s.region_lo.z, s.region_hi.z);
  if (xs.size() * ys.size() * zs.size() > 50'000'000) throw Error("lattice region holds more than 5e7 points");
  std::vector<Vec3> points;
  points.reserve(xs.size() * ys.size() * zs.size());
  for (double z : zs)
    for (double y : ys)
      for (double x : xs) points.push_back({x, y, z});
  return points;
}

void perturb_lammps(std::vector<Vec3>& points, const Vec3& amplitude, std::int32_t seed) {
  if (seed <= 0) throw Error("the lammps perturbation needs a positive seed");
  for (Vec3& p : points) {
    ParkMiller generator = generator_for_point(seed, p);
    p.x += amplitude.x * 2.0 * (generator.uniform() - 0.5);
    p.y += amplitude.y * 2.0 * (generator.uniform() - 0.5);
    p.z += amplitude.z * 2.0 * (generator.uniform() - 0.5);
  }
}

void perturb_mt19937(std::vector<Vec3>& points, const Vec3& amplitude, std::uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (Vec3& p : points) {
    p.x += amplitude.x * unit(generator);
    p.y += amplitude.y * unit(generator);
    p.z += amplitude.z * unit(generator);
  }
}

std::vector<PositionRow> read_positions(const std::filesystem::path& path) {
  const CsvTable table = read_csv(path);
  const size_t x = table.column("x_m"), y = table.column("y_m"), z = table.column("z_m");
  const auto radius = table.find_column("radius_m");
  std::vector<PositionRow> rows;
  for (size_t row = 0; row < table.size(); ++row) {
    PositionRow r;
    r.position = {table.number(row, x), table.number(row, y), table.number(row, z)};
    if (radius) r.radius_m = table.number(row, *radius);
    if (!is_finite(r.position)) throw Error(table.where(row) + ": position must be finite");
    rows.push_back(r);
  }
  return rows;
}

}  // namespace cor::dem

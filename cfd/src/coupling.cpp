#include "cor/cfd/coupling.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <numbers>
#include <string>

#include "cor/common/error.hpp"
#include "cor/common/threads.hpp"

namespace cor::cfd {

namespace {


// The first chunk's error (the lowest particle index, as a serial loop would throw it).
struct ChunkErrors {
  std::vector<std::exception_ptr> errors;
  explicit ChunkErrors(size_t chunks) : errors(chunks) {}
  void rethrow_first() const {
    for (const std::exception_ptr& e : errors)
      if (e) std::rethrow_exception(e);
  }
};

}  // namespace

double sphere_volume(double radius) { return 4.0 / 3.0 * std::numbers::pi * radius * radius * radius; }

void CouplingSettings::validate() const {
  if (!(kernel_half_width_diameters > 0) || !std::isfinite(kernel_half_width_diameters))
    throw Error("coupling: kernel_half_width_diameters must be positive");
  if (!(min_void_fraction > 0 && min_void_fraction < 1))
    throw Error("coupling: min_void_fraction must lie in (0, 1)");
  if (threads < 0) throw Error("coupling: threads must be >= 0 (0: all cores)");
}

Coupling::Coupling(const Grid& grid, const DragModel& drag, CouplingSettings settings)
    : grid_(grid), drag_(drag), settings_(settings) {
  settings_.validate();
  threads_ = available_threads(settings_.threads);
  deposit_choice_ = forces_choice_ = ThreadChoice(settings_.threads, threads_);
}

// Hat-kernel weights of one particle over the cells within reach, normalised to one. The kernel is a
// product of one hat per axis, so the weights are products of per-axis weights, each axis normalised alone
// (the sum of the products is the product of the sums). Along an axis, in cell units s = (x - lo)/h - 0.5
// (cell c's centre at c) and reach = half/h, the cells with a positive weight 1 - |c - s|/reach are those
// strictly within reach: floor(s - reach) < c < ceil(s + reach), counted without a test per cell.
void Coupling::spread(Chunk& chunk, const Vec3& x, double diameter) const {
  constexpr int kMaxReach = 16;  // cells per axis: a kernel of half-width h reaches 2-3
  std::array<std::array<double, kMaxReach>, 3> weight;
  std::array<size_t, 3> first_offset{};
  std::array<int, 3> count{};
  std::array<double, 3> inverse_total{};
  const std::array<size_t, 3> stride{1, static_cast<size_t>(grid_.n(0)),
                                     static_cast<size_t>(grid_.n(0)) * grid_.n(1)};
  for (int a = 0; a < 3; ++a) {
    const double h = grid_.h(a);
    const double reach = std::max(settings_.kernel_half_width_diameters * diameter, h) / h;
    const double s = (x[a] - grid_.lo(a)) / h - 0.5;
    const int first = std::max(0, static_cast<int>(std::floor(s - reach)) + 1);
    const int last = std::min({grid_.n(a) - 1, static_cast<int>(std::ceil(s + reach)) - 1, first + kMaxReach - 1});
    const double inverse_reach = 1 / reach;
    double total = 0;
    for (int c = first; c <= last; ++c) {
      const double w = std::max(0.0, 1 - std::abs(c - s) * inverse_reach);  // > 0 but for rounding
      weight[a][c - first] = w;
      total += w;
    }
    count[a] = std::max(0, last - first + 1);
    first_offset[a] = stride[a] * static_cast<size_t>(std::max(first, 0));
    if (!(total > 0)) throw Error("coupling: a particle reaches no cell centre");
    inverse_total[a] = 1 / total;
  }
  const double scale = inverse_total[0] * inverse_total[1] * inverse_total[2];
  const size_t base = first_offset[0] + first_offset[1] + first_offset[2];
  for (int k = 0; k < count[2]; ++k)
    for (int j = 0; j < count[1]; ++j) {
      const double wjk = scale * weight[1][j] * weight[2][k];
      const size_t row = base + stride[1] * j + stride[2] * k;
      for (int i = 0; i < count[0]; ++i) chunk.weights.push_back({row + i, wjk * weight[0][i]});
    }
}

// One chunk's weights and solid volume (into `solids`, zero on entry).
void Coupling::deposit_chunk(const ParticleView& particles, Chunk& chunk, std::vector<double>& solids) {
  chunk.first.assign(1, 0);
  chunk.weights.clear();
  chunk.volume = 0;
  chunk.lo = std::numeric_limits<size_t>::max();
  chunk.hi = 0;
  for (size_t p = chunk.begin; p < chunk.end; ++p) {
    const Vec3& x = particles.positions[p];
    if (!grid_.contains(x))
      throw Error("coupling: particle " + std::to_string(p) + " at (" + std::to_string(x.x) + ", " +
                  std::to_string(x.y) + ", " + std::to_string(x.z) + ") is outside the gas grid");
    if (!(particles.radii[p] > 0)) throw Error("coupling: particle " + std::to_string(p) + " has radius <= 0");
    const size_t from = chunk.weights.size();
    try {
      spread(chunk, x, 2 * particles.radii[p]);
    } catch (const Error& e) {
      throw Error(std::string(e.what()) + " (particle " + std::to_string(p) + ")");
    }
    const double volume = sphere_volume(particles.radii[p]);
    for (size_t n = from; n < chunk.weights.size(); ++n) solids[chunk.weights[n].cell] += chunk.weights[n].w * volume;
    // The cells of one particle increase along its weights.
    chunk.lo = std::min(chunk.lo, chunk.weights[from].cell);
    chunk.hi = std::max(chunk.hi, chunk.weights.back().cell + 1);
    chunk.first.push_back(chunk.weights.size());
    chunk.volume += volume;
  }
  if (chunk.lo > chunk.hi) chunk.lo = chunk.hi = 0;
}

size_t Coupling::cell_union_lo() const {
  size_t lo = std::numeric_limits<size_t>::max();
  for (const Chunk& c : chunks_)
    if (c.hi > c.lo) lo = std::min(lo, c.lo);
  return std::min(lo, grid_.cell_count());
}

size_t Coupling::cell_union_hi() const {
  size_t hi = 0;
  for (const Chunk& c : chunks_) hi = std::max(hi, c.hi);
  return hi;
}

void Coupling::deposit(const ParticleView& particles) {
  const size_t count = particles.positions.size();
  if (particles.radii.size() != count || particles.velocities.size() != count)
    throw Error("coupling: positions, velocities and radii differ in length");
  const size_t cells = grid_.cell_count();
  chunks_.resize(count >= kChunks * kMinParticlesPerChunk ? kChunks : 1);
  if (chunk_solids_.size() != chunks_.size() || chunk_solids_.front().size() != cells)
    chunk_solids_.assign(chunks_.size(), std::vector<double>(cells, 0.0));
  for (size_t t = 0; t < chunks_.size(); ++t) {
    chunks_[t].begin = count * t / chunks_.size();
    chunks_[t].end = count * (t + 1) / chunks_.size();
  }
  particle_count_ = 0;  // until this deposit has succeeded
  const int chunk_count = static_cast<int>(chunks_.size());
  const int team = std::min(deposit_choice_.begin(), chunk_count);
  ChunkErrors errors(chunks_.size());
#pragma omp parallel for num_threads(team) schedule(static) if (team > 1)
  for (int t = 0; t < chunk_count; ++t) {
    try {
      deposit_chunk(particles, chunks_[static_cast<size_t>(t)], chunk_solids_[static_cast<size_t>(t)]);
    } catch (...) {
      errors.errors[static_cast<size_t>(t)] = std::current_exception();
    }
  }
  const size_t lo = cell_union_lo(), hi = cell_union_hi();
  // Sum the chunks' solids in chunk order (clearing them), and the void fraction, plane by plane; the
  // clipped volume per plane, added in plane order.
  solids_.resize(cells);
  eps_.resize(cells);
  clipped_per_plane_.assign(static_cast<size_t>(grid_.n(2)), 0.0);
  const double cell_volume = grid_.cell_volume(), min_eps = settings_.min_void_fraction;
  const size_t plane = static_cast<size_t>(grid_.n(0)) * grid_.n(1);
#pragma omp parallel for num_threads(team) schedule(static) if (team > 1)
  for (int k = 0; k < grid_.n(2); ++k) {
    double clipped = 0;
    for (size_t c = plane * k; c < plane * (k + 1); ++c) {
      double solid = 0;
      if (c >= lo && c < hi)
        for (std::vector<double>& part : chunk_solids_) {
          solid += part[c];
          part[c] = 0;
        }
      solids_[c] = solid;
      const double eps = 1 - solid / cell_volume;
      eps_[c] = std::max(eps, min_eps);
      clipped += (eps_[c] - eps) * cell_volume;
    }
    clipped_per_plane_[static_cast<size_t>(k)] = clipped;
  }
  deposit_choice_.done();
  errors.rethrow_first();
  clipped_ = 0;
  for (double c : clipped_per_plane_) clipped_ += c;
  solids_on_grid_ = 0;
  for (const Chunk& c : chunks_) solids_on_grid_ += c.volume;
  particle_count_ = count;
}

ParticleForces Coupling::forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange) const {
  ParticleForces out;
  forces(particles, gas, exchange, out);
  return out;
}

// Only the cells some particle reaches (those holding solids: a bed fills a fifth of the spouted bed's box).
void Coupling::sample_gas(const GasSolver& gas) const {
  samples_.resize(grid_.cell_count());
  const std::vector<double>& gas_eps = gas.void_fraction();
  const int team = std::min(active_threads_, static_cast<int>(chunks_.size()));
#pragma omp parallel for num_threads(team) schedule(static) if (team > 1)
  for (int k = 0; k < grid_.n(2); ++k)
    for (int j = 0; j < grid_.n(1); ++j)
      for (int i = 0; i < grid_.n(0); ++i) {
        const size_t id = grid_.cell(i, j, k);
        if (!(solids_[id] > 0)) continue;
        samples_[id] = {gas_eps[id], gas.cell_velocity({i, j, k}), gas.cell_pressure_gradient({i, j, k})};
      }
}

void Coupling::forces_chunk(const ParticleView& particles, const GasSolver& gas, const Chunk& chunk,
                            std::vector<CellExchange>& exchange, ParticleForces& out) const {
  const double inverse_cell_volume = 1 / grid_.cell_volume();
  for (size_t p = chunk.begin; p < chunk.end; ++p) {
    const Weight* w_begin = chunk.weights.data() + chunk.first[p - chunk.begin];
    const Weight* w_end = chunk.weights.data() + chunk.first[p - chunk.begin + 1];
    double eps = 0;
    Vec3 u, grad_p;
    for (const Weight* wt = w_begin; wt != w_end; ++wt) {
      const CellSample& s = samples_[wt->cell];
      eps += wt->w * s.eps;
      u.x += wt->w * s.velocity.x;
      u.y += wt->w * s.velocity.y;
      u.z += wt->w * s.velocity.z;
      grad_p.x += wt->w * s.pressure_gradient.x;
      grad_p.y += wt->w * s.pressure_gradient.y;
      grad_p.z += wt->w * s.pressure_gradient.z;
    }
    const Vec3& v = particles.velocities[p];
    const Vec3 slip{u.x - v.x, u.y - v.y, u.z - v.z};
    const double diameter = 2 * particles.radii[p], volume = sphere_volume(particles.radii[p]);
    const DragInput in{eps, std::sqrt(slip.x * slip.x + slip.y * slip.y + slip.z * slip.z), diameter,
                       gas.density(), gas.viscosity()};
    const double k_vp = drag_.coefficient(in) * volume;  // force per unit slip [kg/s]
    out.void_fraction[p] = eps;
    out.reynolds[p] = in.reynolds();
    out.drag[p] = {k_vp * slip.x, k_vp * slip.y, k_vp * slip.z};
    out.pressure_gradient[p] = {-volume * grad_p.x, -volume * grad_p.y, -volume * grad_p.z};
    const double k_per_volume = k_vp * inverse_cell_volume;
    for (const Weight* wt = w_begin; wt != w_end; ++wt) {
      CellExchange& e = exchange[wt->cell];
      const double beta = wt->w * k_per_volume;
      e.beta += beta;
      e.beta_velocity.x += beta * v.x;
      e.beta_velocity.y += beta * v.y;
      e.beta_velocity.z += beta * v.z;
    }
  }
}

void Coupling::forces(const ParticleView& particles, const GasSolver& gas, MomentumExchange& exchange,
                      ParticleForces& out) const {
  const size_t count = particles.positions.size();
  if (count != particle_count_ || chunks_.empty())
    throw Error("coupling: forces() needs deposit() with the same particles first");
  out.drag.resize(count);
  out.pressure_gradient.resize(count);
  out.void_fraction.resize(count);
  out.reynolds.resize(count);
  const int chunk_count = static_cast<int>(chunks_.size());
  active_threads_ = forces_choice_.begin();
  const int team = std::min(active_threads_, chunk_count);
  sample_gas(gas);
  const size_t cells = grid_.cell_count();
  if (chunk_exchange_.size() != chunks_.size() || chunk_exchange_.front().size() != cells)
    chunk_exchange_.assign(chunks_.size(), std::vector<CellExchange>(cells, CellExchange{}));
#pragma omp parallel for num_threads(team) schedule(static) if (team > 1)
  for (int t = 0; t < chunk_count; ++t)
    forces_chunk(particles, gas, chunks_[static_cast<size_t>(t)], chunk_exchange_[static_cast<size_t>(t)], out);
  // The chunks' exchange summed in chunk order (and cleared) into the gas's arrays, zero where no particle reaches.
  const size_t lo = cell_union_lo(), hi = cell_union_hi();
  double* beta = exchange.beta.data();
  std::array<double*, 3> beta_velocity{exchange.beta_velocity[0].data(), exchange.beta_velocity[1].data(),
                                       exchange.beta_velocity[2].data()};
#pragma omp parallel for num_threads(team) schedule(static) if (team > 1)
  for (size_t c = 0; c < cells; ++c) {
    CellExchange sum{};
    if (c >= lo && c < hi)
      for (std::vector<CellExchange>& part : chunk_exchange_) {
        CellExchange& e = part[c];
        sum.beta += e.beta;
        sum.beta_velocity.x += e.beta_velocity.x;
        sum.beta_velocity.y += e.beta_velocity.y;
        sum.beta_velocity.z += e.beta_velocity.z;
        e = {};
      }
    beta[c] = sum.beta;
    beta_velocity[0][c] = sum.beta_velocity.x;
    beta_velocity[1][c] = sum.beta_velocity.y;
    beta_velocity[2][c] = sum.beta_velocity.z;
  }
  forces_choice_.done();
}

}  // namespace cor::cfd

// Percentile bootstrap of the band and temperature fits, parallel over resamples. Each resample draws
// from its own generator seeded by (seed, resample index), so the result does not depend on the number
// of threads or their timing.
#include <random>
#include <thread>

#include "fit_parts.hpp"

namespace cor::fitting::detail {

namespace {

// SplitMix64: decorrelates the per-resample seeds of consecutive indices.
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t index) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (index + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

template <typename T>
std::vector<T> resample(const std::vector<T>& items, std::mt19937_64& rng) {
  std::vector<T> out(items.size());
  if (items.empty()) return out;
  std::uniform_int_distribution<size_t> pick(0, items.size() - 1);
  for (auto& item : out) item = items[pick(rng)];
  return out;
}

// Rows are resampled within each temperature group so that every temperature stays represented.
MaterialRows resample_material(const MaterialRows& m, const FitOptions& options, std::mt19937_64& rng) {
  std::map<long, std::vector<size_t>> by_temperature;
  for (size_t i = 0; i < m.rows.size(); ++i)
    by_temperature[std::lround(row_temperature_K(*m.rows[i], options))].push_back(i);
  MaterialRows out{m.material, m.T_melt_K, {}, {}};
  for (const auto& [T, indices] : by_temperature)
    for (size_t i : resample(indices, rng)) out.rows.push_back(m.rows[i]), out.band_of_row.push_back(m.band_of_row[i]);
  return out;
}

void one_resample(const BootstrapInput& in, const FitOptions& options, size_t b, BootstrapOutput& out,
                  std::vector<char>& band_failed, std::vector<char>& material_failed, std::vector<char>& own_failed) {
  std::mt19937_64 rng(mix_seed(options.seed, b));
  std::vector<Band> bands = in.table_bands;
  for (size_t k = 0; k < in.band_pairs.size(); ++k) {
    if (in.band_pairs[k].empty()) continue;
    std::vector<PairRows> drawn;
    drawn.reserve(in.band_pairs[k].size());
    for (const auto* pair : in.band_pairs[k]) drawn.push_back({pair->particle, pair->plate, pair->E_star_GPa, resample(pair->rows, rng)});
    std::vector<const PairRows*> pointers;
    for (const auto& pair : drawn) pointers.push_back(&pair);
    const BandFit fit = fit_band(pointers, in.table_bands[k], options, &in.band_fits[k], false);
    if (!fit.ok) {
      band_failed[k * options.bootstrap + b] = 1;
      continue;
    }
    bands[k] = fit.band;
    out.band_samples[k][b] = band_fitted_coefficients(fit.band);
  }
  for (size_t p = 0; p < in.own_pairs.size(); ++p) {
    const PairRows& pair = *in.own_pairs[p];
    const PairRows drawn{pair.particle, pair.plate, pair.E_star_GPa, resample(pair.rows, rng)};
    const BandFit fit = fit_band({&drawn}, in.own_priors[p], options, &in.own_fits[p], false);
    if (!fit.ok) {
      own_failed[p * options.bootstrap + b] = 1;
      continue;
    }
    out.own_samples[p][b] = {fit.band.c(1), fit.band.C2_star(pair.E_star_GPa), fit.band.c(3), fit.band.c(4)};
  }
  for (size_t m = 0; m < in.materials.size(); ++m) {
    const SolveResult r = fit_material(resample_material(in.materials[m], options, rng), bands, options,
                                       in.material_start[m], false);
    if (!r.converged) {
      material_failed[m * options.bootstrap + b] = 1;
      continue;
    }
    out.material_samples[m][b] = {r.params[kA1], r.params[kA2]};
  }
}

}  // namespace

BootstrapOutput run_bootstrap(const BootstrapInput& in, const FitOptions& options) {
  const size_t B = options.bootstrap;
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  BootstrapOutput out;
  out.band_samples.assign(in.band_pairs.size(), std::vector<std::array<double, 5>>(B, {nan, nan, nan, nan, nan}));
  out.material_samples.assign(in.materials.size(), std::vector<std::array<double, 2>>(B, {nan, nan}));
  out.own_samples.assign(in.own_pairs.size(), std::vector<std::array<double, 4>>(B, {nan, nan, nan, nan}));
  std::vector<char> own_failed(in.own_pairs.size() * B, 0);
  // Failure flags per (part, resample): each thread writes only its own resamples' slots.
  std::vector<char> band_failed(in.band_pairs.size() * B, 0), material_failed(in.materials.size() * B, 0);
  const unsigned threads = std::max(1u, std::min<unsigned>(options.threads, static_cast<unsigned>(B)));
  std::vector<std::thread> workers;
  for (unsigned w = 0; w < threads; ++w)
    workers.emplace_back([&, w] {
      for (size_t b = w; b < B; b += threads) one_resample(in, options, b, out, band_failed, material_failed, own_failed);
    });
  for (auto& worker : workers) worker.join();
  out.band_failures.assign(in.band_pairs.size(), 0);
  out.material_failures.assign(in.materials.size(), 0);
  for (size_t k = 0; k < in.band_pairs.size(); ++k)
    for (size_t b = 0; b < B; ++b) out.band_failures[k] += band_failed[k * B + b];
  for (size_t m = 0; m < in.materials.size(); ++m)
    for (size_t b = 0; b < B; ++b) out.material_failures[m] += material_failed[m * B + b];
  out.own_failures.assign(in.own_pairs.size(), 0);
  for (size_t p = 0; p < in.own_pairs.size(); ++p)
    for (size_t b = 0; b < B; ++b) out.own_failures[p] += own_failed[p * B + b];
  return out;
}

}  // namespace cor::fitting::detail

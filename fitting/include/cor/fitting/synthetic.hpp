#pragma once
// The synthetic sample dataset: Table 6.1's pairs at the speeds of Table 3.13 and the temperatures of
// Table 3.12, drawn from a known law (by default the thesis's, Tables 6.2/6.3) with Gaussian noise.
// Written by `cor fit --make-synthetic FILE`; the file's header says how it was made.
#include <cstdint>
#include <filesystem>
#include <string>

#include "cor/fitting/table.hpp"

namespace cor::fitting {

struct SyntheticOptions {
  std::uint64_t seed = 20240601;
  double noise = 0.01;        // standard deviation of the COR noise, also written as cor_std
  int speeds_per_pair = 8;    // evenly spaced over the pair's Table 3.13 range
  int drops_per_speed = 3;    // repeats; each drop's speed jitters by +-2 % (drop-height repeatability)
};

// CSV text in the dataset.csv form (with E_star_GPa recomputed by Eq. 61 from Table 6.1's E and nu).
std::string make_synthetic_dataset(const CoefficientTable& truth, const SyntheticOptions& options);
// The same written to `path` (atomic), with how it was made in the sidecar PATH.json.
void write_synthetic_dataset(const std::filesystem::path& path, const CoefficientTable& truth, const SyntheticOptions& options);

}  // namespace cor::fitting

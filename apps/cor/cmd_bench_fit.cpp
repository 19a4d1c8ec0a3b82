// cor bench-fit: times a full refit of the sample dataset with 1000 bootstrap resamples (issue 4's
// target: <= 5 s on 2 cores). Writes nothing; prints the times of each repetition and the best.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "cor/fitting/fit.hpp"

namespace {

struct BenchArgs {
  std::string dataset = "data_samples/fitting/synthetic_dataset.csv";
  size_t bootstrap = 1000;
  unsigned threads = 2;
  int repeats = 3;
};

void run_bench(const BenchArgs& a) {
  using namespace cor::fitting;
  const MaterialDatabase materials = MaterialDatabase::bundled();
  FitOptions options;
  options.bootstrap = a.bootstrap;
  options.threads = std::max(1u, a.threads);
  double best = 1e300;
  for (int r = 0; r < std::max(1, a.repeats); ++r) {
    const auto start = std::chrono::steady_clock::now();
    // The whole refit: reading the file, every fit, the cross-validation and the bootstrap.
    const Dataset data = load_dataset(a.dataset, materials);
    const FitResult result = fit_dataset(data, CoefficientTable::thesis_default(), materials, options);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    best = std::min(best, seconds);
    std::printf("refit %d: %zu rows, %zu bootstrap resamples, %u threads: %.3f s (law RMSE %.4f)\n", r + 1, data.rows.size(),
                result.bootstrap_resamples, options.threads, seconds, result.overall.rmse);
  }
  std::printf("best of %d: %.3f s (target <= 5 s on 2 cores)\n", std::max(1, a.repeats), best);
}

}  // namespace

void register_bench_fit(CLI::App& app) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand("bench-fit", "benchmark: full refit of the sample dataset with bootstrap");
  cmd->add_option("dataset", a->dataset, "dataset to refit")->capture_default_str();
  cmd->add_option("--bootstrap", a->bootstrap, "bootstrap resamples")->capture_default_str();
  cmd->add_option("--threads", a->threads, "threads")->capture_default_str();
  cmd->add_option("--repeats", a->repeats, "repetitions")->capture_default_str();
  cmd->callback([a] { run_bench(*a); });
}

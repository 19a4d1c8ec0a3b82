// bench_dem_first_overlap_e CASE.json OUT_DIR [THREADS]: `cor dem run` of a case (run_case, the same outputs
// in OUT_DIR) that also writes OUT_DIR/first_overlap_e.csv, the e the restitution model fixed at every first
// overlap (impact_speed_mps,e,wall), for comparison with cor-lammps's contacts.csv. The model is wrapped,
// not changed: it is asked once per contact, at first overlap, so every call is one contact.
#include <array>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <vector>

#include "cor/common/csv.hpp"
#include "cor/dem/case.hpp"
#include "cor/dem/run.hpp"

namespace {

class Recording final : public cor::dem::RestitutionModel {
 public:
  explicit Recording(std::shared_ptr<const cor::dem::RestitutionModel> law) : law_(std::move(law)) {}
  double coefficient(const cor::dem::ImpactInfo& impact) const override {
    const double e = law_->coefficient(impact);
    std::lock_guard<std::mutex> lock(mutex_);
    rows_.push_back({impact.normal_speed_mps, e, impact.partner_is_wall ? 1.0 : 0.0});
    return e;
  }
  std::string description() const override { return law_->description(); }
  void save(const std::filesystem::path& path) const {
    cor::CsvWriter csv({"impact_speed_mps", "e", "wall"});
    char a[32], b[32];
    for (const auto& r : rows_) {
      std::snprintf(a, sizeof a, "%.17g", r[0]);
      std::snprintf(b, sizeof b, "%.17g", r[1]);
      csv.add_row({a, b, r[2] > 0 ? "1" : "0"});
    }
    csv.save(path);
  }

 private:
  std::shared_ptr<const cor::dem::RestitutionModel> law_;
  mutable std::mutex mutex_;
  mutable std::vector<std::array<double, 3>> rows_;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s CASE.json OUT_DIR [THREADS]\n", argv[0]);
    return 2;
  }
  try {
    cor::dem::Case c = cor::dem::load_case(argv[1]);
    if (argc > 3) c.setup.threads = std::atoi(argv[3]), c.setup_threads_auto = c.setup.threads == 0;
    auto recording = std::make_shared<Recording>(c.setup.restitution);
    c.setup.restitution = recording;
    cor::dem::RunOptions options;
    options.out_dir = argv[2];
    options.progress = false;
    const auto summary = cor::dem::run_case(std::move(c), options);
    recording->save(options.out_dir / "first_overlap_e.csv");
    std::printf("%s\n", summary.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}

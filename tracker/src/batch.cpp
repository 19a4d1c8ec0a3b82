#include "cor/tracker/batch.hpp"

#include <atomic>
#include <cmath>
#include <mutex>
#include <set>
#include <thread>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/hdf5.hpp"
#include "cor/common/strings.hpp"

namespace cor::tracker {
namespace fs = std::filesystem;

std::vector<Experiment> read_manifest(const fs::path& manifest) {
  CsvTable table = read_csv(manifest);
  for (const char* c : {"source", "particle", "plate", "diameter_mm", "fps", "mm_per_px"}) table.column(c);
  auto temp_c = table.find_column("temperature_C"), temp_k = table.find_column("temperature_K");
  if (!temp_c && !temp_k) throw Error(manifest.string() + ": missing column 'temperature_C' (or 'temperature_K')");
  auto name_col = table.find_column("experiment");
  std::vector<Experiment> out;
  std::set<std::string> names;
  for (size_t row = 0; row < table.size(); ++row) {
    Experiment e;
    e.manifest_line = table.where(row);
    e.source = table.field(row, table.column("source"));
    if (e.source.empty()) throw Error(e.manifest_line + ": empty 'source'");
    if (e.source.is_relative()) e.source = manifest.parent_path() / e.source;
    e.name = name_col && !table.field(row, *name_col).empty() ? table.field(row, *name_col)
                                                               : e.source.filename().string();
    if (e.name.find('/') != std::string::npos || e.name == "." || e.name == "..")
      throw Error(e.manifest_line + ": experiment name '" + e.name + "' is not a folder name");
    if (!names.insert(e.name).second)
      throw Error(e.manifest_line + ": experiment '" + e.name + "' appears twice (add an 'experiment' column)");
    e.particle = table.field(row, table.column("particle"));
    e.plate = table.field(row, table.column("plate"));
    if (e.particle.empty() || e.plate.empty()) throw Error(e.manifest_line + ": empty 'particle' or 'plate'");
    e.diameter_mm = table.number(row, table.column("diameter_mm"));
    if (!(e.diameter_mm > 0)) throw Error(e.manifest_line + ": 'diameter_mm' must be > 0");
    e.temperature_K = temp_k && !table.field(row, *temp_k).empty() ? table.number(row, *temp_k)
                                                                   : table.number(row, *temp_c) + 273.15;
    if (!(e.temperature_K > 0)) throw Error(e.manifest_line + ": temperature below absolute zero");
    e.fps = table.optional_number(row, table.column("fps"));
    e.mm_per_px = table.optional_number(row, table.column("mm_per_px"));
    if (e.fps && !(*e.fps > 0)) throw Error(e.manifest_line + ": 'fps' must be > 0");
    if (e.mm_per_px && !(*e.mm_per_px > 0)) throw Error(e.manifest_line + ": 'mm_per_px' must be > 0");
    out.push_back(e);
  }
  if (out.empty()) throw Error(manifest.string() + ": no experiments");
  return out;
}

size_t BatchResult::failed() const {
  size_t n = 0;
  for (const auto& o : outcomes) n += !o.ok;
  return n;
}

namespace {
// What the outputs depend on: the settings and the experiment's row. Stored in the ".done" marker.
std::string fingerprint(const Experiment& e, const TrackOptions& o) {
  nlohmann::json j{{"settings", settings_json(o, o.fps.value_or(0))},
                   {"source", fs::absolute(e.source).string()},
                   {"version", COR_VERSION}};
  return j.dump();
}

// The newest file the source reads: a folder's frames, or a camera header and its data beside it.
fs::file_time_type newest_input(const fs::path& source) {
  fs::file_time_type newest = fs::last_write_time(source);
  if (fs::is_directory(source)) {
    for (const auto& entry : fs::directory_iterator(source)) newest = std::max(newest, entry.last_write_time());
    return newest;
  }
  for (const char* sibling : {".mraw", ".cih", ".cihx"}) {
    fs::path p = fs::path(source).replace_extension(sibling);
    std::error_code ec;
    if (fs::exists(p, ec)) newest = std::max(newest, fs::last_write_time(p));
  }
  return newest;
}

bool up_to_date(const Experiment& e, const fs::path& dir, const std::string& print) {
  std::error_code ec;
  fs::path marker = dir / ".done";
  if (!fs::exists(marker, ec) || !fs::exists(dir / "bounces.csv", ec)) return false;
  try {
    return read_text_file(marker) == print && fs::last_write_time(marker) > newest_input(e.source);
  } catch (const std::exception&) {
    return false;
  }
}

std::vector<Bounce> read_bounces(const fs::path& csv_path) {
  CsvTable t = read_csv(csv_path);
  std::vector<Bounce> out;
  for (size_t r = 0; r < t.size(); ++r) {
    Bounce b;
    b.index = static_cast<int>(t.number(r, t.column("bounce")));
    b.t_impact_s = t.number(r, t.column("t_impact_s"));
    b.v_impact_mps = t.number(r, t.column("v_impact_mps"));
    b.v_rebound_mps = t.number(r, t.column("v_rebound_mps"));
    b.cor = t.number(r, t.column("cor"));
    b.cor_std = t.number(r, t.column("cor_std"));
    b.measured = t.field(r, t.column("measured")) == "1";
    b.flags = t.field(r, t.column("flags"));
    out.push_back(b);
  }
  return out;
}

ExperimentOutcome run_one(const Experiment& e, const fs::path& out, const BatchOptions& options) {
  ExperimentOutcome outcome{e, false, false, {}, {}};
  const fs::path dir = out / e.name;
  TrackOptions o = options.track;
  o.progress = {};
  if (e.fps) o.fps = e.fps;
  if (e.mm_per_px) o.mm_per_px = e.mm_per_px;
  o.diameter_mm = e.diameter_mm;
  const std::string print = fingerprint(e, o);
  try {
    if (!options.force && up_to_date(e, dir, print)) {
      outcome.bounces = read_bounces(dir / "bounces.csv");
      outcome.ok = outcome.skipped = true;
      return outcome;
    }
    std::error_code ignored;
    fs::remove(dir / ".done", ignored);
    auto source = open_source(e.source);
    TrackResult r = track(*source, o);
    write_track_outputs(r, dir);
    outcome.bounces = r.bounces;
    if (r.bounces.empty()) throw Error("the particle never bounces in view");
    write_file_atomic(dir / ".done", print);  // last: a half-done experiment is never taken as done
    outcome.ok = true;
  } catch (const std::exception& ex) {
    outcome.error = ex.what();
  }
  return outcome;
}
}  // namespace

BatchResult run_batch(const std::vector<Experiment>& experiments, const fs::path& out, const BatchOptions& options) {
  ensure_directory(out);
  BatchResult result;
  result.outcomes.resize(experiments.size());
  std::atomic<size_t> next{0}, done{0};
  std::mutex report;
  auto worker = [&] {
    for (size_t i = next++; i < experiments.size(); i = next++) {
      result.outcomes[i] = run_one(experiments[i], out, options);
      size_t d = ++done;
      std::lock_guard lock(report);
      if (options.on_done) options.on_done(result.outcomes[i], d, experiments.size());
    }
  };
  const int threads = std::max(1, std::min<int>(options.parallel, static_cast<int>(experiments.size())));
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  return result;
}

void write_dataset_csv(const BatchResult& result, const fs::path& path) {
  CsvWriter csv({"experiment", "source", "particle", "plate", "diameter_mm", "temperature_K", "bounce", "t_impact_s",
                 "v_impact_mps", "v_rebound_mps", "cor", "cor_std", "flags"},
                {"cor track-batch dataset: a row per bounce; speeds are normal components in m/s; "
                 "cor = v_rebound / v_impact; cor_std from the ballistic fits' covariance; "
                 "rows with flags were not measured cleanly"});
  for (const auto& o : result.outcomes) {
    if (!o.ok) continue;
    for (const auto& b : o.bounces)
      csv.add_row({o.experiment.name, o.experiment.source.string(), o.experiment.particle, o.experiment.plate,
                   format_double(o.experiment.diameter_mm), format_double(o.experiment.temperature_K),
                   std::to_string(b.index), format_double(b.t_impact_s), format_double(b.v_impact_mps),
                   format_double(b.v_rebound_mps), format_double(b.cor), format_double(b.cor_std),
                   b.measured ? b.flags : (b.flags.empty() ? "not_measured" : b.flags)});
  }
  csv.save(path);
}

}  // namespace cor::tracker

namespace cor::tracker {

void write_dataset_hdf5(const BatchResult& result, const std::filesystem::path& path) {
  using namespace cor::h5;
  std::vector<std::string> experiment, source, particle, plate, flags;
  std::vector<double> diameter, temperature, t, vi, vr, cor, cor_std;
  std::vector<int> bounce;
  for (const auto& o : result.outcomes) {
    if (!o.ok) continue;
    for (const auto& b : o.bounces) {
      experiment.push_back(o.experiment.name), source.push_back(o.experiment.source.string());
      particle.push_back(o.experiment.particle), plate.push_back(o.experiment.plate);
      diameter.push_back(o.experiment.diameter_mm), temperature.push_back(o.experiment.temperature_K);
      bounce.push_back(b.index), t.push_back(b.t_impact_s), vi.push_back(b.v_impact_mps), vr.push_back(b.v_rebound_mps);
      cor.push_back(b.cor), cor_std.push_back(b.cor_std);
      flags.push_back(b.measured ? b.flags : (b.flags.empty() ? "not_measured" : b.flags));
    }
  }
  h5::write_file(path, [&](hid_t file) {
    write_provenance(file, "cor.dataset");
    Handle g = group(file, "dataset");
    write_strings(g, "experiment", experiment);
    write_strings(g, "source", source);
    write_strings(g, "particle", particle);
    write_strings(g, "plate", plate);
    write_doubles(g, "diameter_mm", diameter);
    write_doubles(g, "temperature_K", temperature);
    write_ints(g, "bounce", bounce);
    write_doubles(g, "t_impact_s", t);
    write_doubles(g, "v_impact_mps", vi);
    write_doubles(g, "v_rebound_mps", vr);
    write_doubles(g, "cor", cor);
    write_doubles(g, "cor_std", cor_std);
    write_strings(g, "flags", flags);
  });
}

}  // namespace cor::tracker

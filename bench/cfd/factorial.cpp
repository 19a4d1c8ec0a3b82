// The thesis's 2^k factorial of contact parameters (Table 5.1, Sections 3.4 and 5) on the reduced spouted
// bed: the eight corners of A (friction), B (normal stiffness) and D (normal restitution) at the thesis's
// levels (Table 3.10), C (k_t/k_n) and E (tangential restitution) held at their low levels, so that the runs
// correspond to Table 5.1's cases 1-4 and 9-12. Prints a table of the runs and the main effects on bed
// expansion and kinetic energy beside the thesis's (from its 32 runs and from the same 8), writes
// factorial_runs.csv, factorial_effects.csv and factorial_effects.png. Each run is a separate process (two at
// a time with --jobs 2); a run whose summary.json is complete for the same settings is reused.
//
//   bench_cfd_factorial [--case data_samples/dem/spouted_small.json] [--out out/bench/cfd_factorial]
//                       [--duration 2.5] [--average-from 0.5] [--settle 0.1] [--jobs 1]
//                       [--max-dem-steps 5] [--table ../shared/spec/tables/factorial_table_5_1.csv] [--walls-follow]
//
// Not a test: the eight runs take tens of minutes (docs/cfd.md has the measured table).
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cor/cfd/case.hpp"
#include "cor/cfd/run.hpp"
#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/files.hpp"
#include "cor/common/plot.hpp"
#include "cor/common/strings.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Table 3.10 of the thesis (also the header of factorial_table_5_1.csv).
constexpr double kFriction[2] = {1e-5, 0.60};     // A
constexpr double kStiffness[2] = {200, 2000};     // B, N/m
constexpr double kKtOverKnLow = 0.10;             // C at -1
constexpr double kRestitution[2] = {0.50, 0.98};  // D
constexpr double kTangentialELow = 0.10;          // E at -1
constexpr double kWallFriction = 0.10;           // Table 3.6, held
constexpr double kWallRestitution = 0.97;        // Table 3.6, held

const std::array<std::string, 3> kFactors{"A", "B", "D"};
// Responses: summary key, Table 5.1 column, scale from the table's unit to SI.
// series_column: the series.csv column whose batch means give the response's standard error (empty: none).
// Bed expansion twice: over each run's own settled height (the summary's ratio; the soft and frictionless
// corners settle lower, which alone raises their ratio) and over one height common to all runs (the mean
// settled height of the eight), as the thesis's runs share one initial bed height (0.19 m, Table 3.6).
struct Response {
  std::string key, table_column, label, series_column;
  double table_to_si;
};
const std::string kCommonExpansion = "bed_expansion_common_h0";
const std::vector<Response> kResponses{
    {"bed_expansion_ratio", "bed_expansion_ratio", "bed expansion", "expansion_ratio", 1.0},
    {kCommonExpansion, "bed_expansion_ratio", "expansion, common h0", "bed_height_m", 1.0},
    {"ke_translational_J", "ke_translation_uJ", "KE translational", "ke_translational_J", 1e-6},
    {"ke_rotational_J", "ke_rotational_uJ", "KE rotational", "ke_rotational_J", 1e-6},
    {"dp_std_Pa", "dp_std_Pa", "dp std", "", 1.0}};
constexpr int kBatches = 7;  // batch means over the window: ~0.4 s each, two spout cycles

struct Settings {
  fs::path case_file, out, table;
  double duration = 2.5, average_from = 0.5, settle = 0.1;
  int jobs = 1, max_dem_steps = 5;
  bool walls_held = true;  // false: the factors change the wall contacts too (one parameter set)
};

struct Corner {
  std::array<int, 3> level;  // -1 / +1 for A, B, D
  fs::path dir;
  json summary;
};

// Standard error of a run's window mean from the batch means of its series (rows every series_every gas
// steps): the samples are correlated over a spout cycle, the batches of ~0.4 s much less.
double batch_standard_error(const fs::path& series, const std::string& column, double from_s) {
  if (column.empty()) return NAN;
  const cor::CsvTable t = cor::read_csv(series);
  const size_t ct = t.column("time_s"), cv = t.column(column);
  std::vector<double> v;
  for (size_t r = 0; r < t.size(); ++r)
    if (t.number(r, ct) >= from_s) v.push_back(t.number(r, cv));
  if (v.size() < 2 * kBatches) return NAN;
  std::vector<double> means(kBatches, 0);
  const size_t per = v.size() / kBatches;
  for (int b = 0; b < kBatches; ++b) {
    for (size_t i = 0; i < per; ++i) means[b] += v[b * per + i] / static_cast<double>(per);
  }
  double m = 0, var = 0;
  for (double x : means) m += x / kBatches;
  for (double x : means) var += (x - m) * (x - m) / (kBatches - 1);
  return std::sqrt(var / kBatches);
}

int bit(int run, int factor) { return (run >> factor) & 1 ? 1 : -1; }

json corner_case(const json& base, const Corner& k, const Settings& s) {
  json j = base;
  // The factors are particle-particle values; by default the walls keep Table 3.6's friction 0.1 and e
  // 0.97 (the thesis lists them apart). The wall stiffness follows B: Table 3.6 gives one spring constant.
  json& contact = j["dem"]["contact"];
  contact["mu"] = kFriction[k.level[0] > 0];
  contact["kn_N_per_m"] = kStiffness[k.level[1] > 0];
  contact["kt_over_kn"] = kKtOverKnLow;
  contact["e_t"] = kTangentialELow;
  j["dem"]["restitution"]["kind"] = "constant";
  j["dem"]["restitution"]["e"] = kRestitution[k.level[2] > 0];
  if (s.walls_held) {
    j["dem"]["wall_contact"] = {{"mu", kWallFriction}};
    j["dem"]["restitution"]["wall_e"] = kWallRestitution;
  }
  j["dem"]["time"]["duration_s"] = s.settle;  // the bed re-settles at the corner's stiffness
  j["dem"]["threads"] = 1;
  j["coupling"]["duration_s"] = s.duration;
  j["coupling"]["average_from_s"] = s.average_from;
  j["coupling"]["dem_steps_per_gas_step"] = s.max_dem_steps;
  return j;
}

// A finished run of the same case: its summary says ok and it was made from the same case text.
bool reusable(const Corner& k, const json& c) {
  if (!fs::exists(k.dir / "summary.json") || !fs::exists(k.dir / "case.json")) return false;
  try {
    const json old = json::parse(cor::read_text_file(k.dir / "case.json"));
    const json s = json::parse(cor::read_text_file(k.dir / "summary.json"));
    return old == c && s.value("status", "") == "ok";
  } catch (const std::exception&) {
    return false;
  }
}

// Runs the corners, at most `jobs` processes at a time; returns false if any failed.
bool run_corners(std::vector<Corner>& corners, const json& base, const Settings& s) {
  std::map<pid_t, size_t> running;
  bool ok = true;
  auto reap_one = [&] {
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid <= 0) return;
    const size_t i = running.at(pid);
    running.erase(pid);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::fprintf(stderr, "run %zu failed (see %s/summary.json)\n", i + 1, corners[i].dir.c_str());
      ok = false;
    }
  };
  for (size_t i = 0; i < corners.size(); ++i) {
    const json c = corner_case(base, corners[i], s);
    if (reusable(corners[i], c)) {
      std::printf("run %zu: reusing %s\n", i + 1, corners[i].dir.c_str());
      continue;
    }
    while (static_cast<int>(running.size()) >= s.jobs) reap_one();
    cor::ensure_directory(corners[i].dir);
    std::fflush(stdout);
    const pid_t pid = ::fork();
    if (pid < 0) throw cor::Error("fork failed");
    if (pid == 0) {
      int rc = 0;
      try {
        const cor::cfd::CfdCase cc =
            cor::cfd::cfd_case_from_json(c, s.case_file.parent_path(), "factorial_" + std::to_string(i + 1));
        cor::cfd::run_cfd_case(cc, {corners[i].dir, false});
        cor::write_file_atomic(corners[i].dir / "case.json", c.dump(2) + "\n");  // last: marks it complete
      } catch (const std::exception& e) {
        std::fprintf(stderr, "run %zu: %s\n", i + 1, e.what());
        rc = 1;
      }
      std::fflush(nullptr);
      ::_exit(rc);
    }
    std::printf("run %zu started (A %+d, B %+d, D %+d) in %s\n", i + 1, corners[i].level[0], corners[i].level[1],
                corners[i].level[2], corners[i].dir.c_str());
    running[pid] = i;
  }
  while (!running.empty()) reap_one();
  return ok;
}

// Main effect of each factor: mean response at +1 minus mean at -1.
std::array<double, 3> main_effects(const std::vector<std::array<int, 3>>& levels, const std::vector<double>& y) {
  std::array<double, 3> e{};
  for (int f = 0; f < 3; ++f) {
    double hi = 0, lo = 0;
    int nh = 0, nl = 0;
    for (size_t r = 0; r < y.size(); ++r) (levels[r][f] > 0 ? (hi += y[r], ++nh) : (lo += y[r], ++nl));
    e[f] = hi / nh - lo / nl;
  }
  return e;
}

struct ThesisEffects {
  std::array<double, 3> all32{}, same8{};
  std::array<double, 8> same8_values{};  // the thesis's response in our run order
};

// Table 5.1: effects of A, B, D over all 32 runs and over the 8 with C = E = -1 (our corners).
std::map<std::string, ThesisEffects> thesis_effects(const fs::path& table) {
  std::map<std::string, ThesisEffects> out;
  if (!fs::exists(table)) return out;
  const cor::CsvTable t = cor::read_csv(table);
  const size_t ca = t.column("A"), cb = t.column("B"), cc = t.column("C"), cd = t.column("D"), ce = t.column("E");
  for (const Response& r : kResponses) {
    std::vector<std::array<int, 3>> all_levels, same_levels;
    std::vector<double> all_y, same_y;
    ThesisEffects te;
    for (size_t row = 0; row < t.size(); ++row) {
      const std::array<int, 3> lv{static_cast<int>(t.number(row, ca)), static_cast<int>(t.number(row, cb)),
                                  static_cast<int>(t.number(row, cd))};
      const double y = t.number(row, t.column(r.table_column)) * r.table_to_si;
      all_levels.push_back(lv), all_y.push_back(y);
      if (t.number(row, cc) < 0 && t.number(row, ce) < 0) {
        same_levels.push_back(lv), same_y.push_back(y);
        const int run = (lv[0] > 0) + 2 * (lv[1] > 0) + 4 * (lv[2] > 0);
        te.same8_values[static_cast<size_t>(run)] = y;
      }
    }
    te.all32 = main_effects(all_levels, all_y);
    te.same8 = main_effects(same_levels, same_y);
    out[r.key] = te;
  }
  return out;
}

// Factors by decreasing |effect|, e.g. "D > A > B".
std::string order(const std::array<double, 3>& e) {
  std::array<int, 3> idx{0, 1, 2};
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return std::abs(e[a]) > std::abs(e[b]); });
  return kFactors[idx[0]] + " > " + kFactors[idx[1]] + " > " + kFactors[idx[2]];
}

std::string signs(const std::array<double, 3>& e) {
  std::string s;
  for (int f = 0; f < 3; ++f) s += kFactors[f] + (e[f] >= 0 ? "+ " : "- ");
  return cor::trim(s);
}

void plot_effects(const fs::path& path, const std::vector<std::array<double, 3>>& ours,
                  const std::vector<std::array<double, 3>>& thesis, const std::vector<double>& means,
                  const std::vector<double>& thesis_means) {
  cor::Plot plot("Main effects over the mean response (thick: ours; thin: Table 5.1, 32-run effects over its 8 matching runs)",
                 "factor (A = 0, B = 1, D = 2), one bar per response", "effect / mean response");
  for (size_t r = 0; r < ours.size(); ++r) {
    for (int f = 0; f < 3; ++f) {
      const double x = f + 0.1 * (static_cast<double>(r) - 2.0);
      plot.line({x, x}, {0, ours[r][f] / means[r]}, cor::palette(r), f == 0 ? kResponses[r].label : "", 9);
      if (!thesis.empty() && thesis_means[r] != 0)
        plot.line({x + 0.035, x + 0.035}, {0, thesis[r][f] / thesis_means[r]}, cor::palette(r), "", 3, true);
    }
  }
  plot.horizontal_line(0, cor::palette(7), false).x_range(-0.5, 2.5);
  plot.save_png(path);
}

int run(const Settings& s) {
  const json base = json::parse(cor::read_text_file(s.case_file));
  cor::ensure_directory(s.out);
  std::vector<Corner> corners;
  for (int r = 0; r < 8; ++r)
    corners.push_back({{bit(r, 0), bit(r, 1), bit(r, 2)}, s.out / ("run_" + std::to_string(r + 1)), {}});
  const bool ok = run_corners(corners, base, s);
  if (!ok) {
    std::fprintf(stderr, "not every run finished; no effects computed\n");
    return 1;
  }
  double common_h0 = 0;
  for (Corner& k : corners) {
    k.summary = json::parse(cor::read_text_file(k.dir / "summary.json"));
    common_h0 += k.summary.at("settled_bed_height_m").get<double>() / static_cast<double>(corners.size());
  }
  for (Corner& k : corners) k.summary[kCommonExpansion] = k.summary.at("bed_height_m").get<double>() / common_h0;
  const auto thesis = thesis_effects(s.table);

  std::vector<std::string> header{"run", "table_5_1_case", "A", "B", "D", "mu", "kn_N_per_m", "e_n", "wall_s"};
  for (const Response& r : kResponses)
    header.push_back(r.key), header.push_back(r.key + "_se"), header.push_back("thesis_" + r.key);
  cor::CsvWriter runs(header, {"2^3 corners of A, B, D on the reduced spouted bed; C = kt/kn 0.10, E = e_t 0.10 "
                               "(Table 5.1 cases 1-4, 9-12); thesis values from Table 5.1 in SI units"});
  std::printf("\n%3s %5s %3s %3s %3s %10s %9s %12s %12s %10s | thesis: %8s %12s %12s %9s\n", "run", "case", "A", "B",
              "D", "expansion", "common h0", "KE_t (J)", "KE_r (J)", "dp_std", "expans.", "KE_t (J)", "KE_r (J)", "dp_std");
  std::vector<std::array<int, 3>> levels;
  std::vector<std::vector<double>> y(kResponses.size()), se(kResponses.size());
  for (size_t i = 0; i < corners.size(); ++i) {
    const Corner& k = corners[i];
    levels.push_back(k.level);
    const int table_case = 1 + static_cast<int>(i % 4) + (i >= 4 ? 8 : 0);
    std::vector<std::string> row{std::to_string(i + 1), std::to_string(table_case), std::to_string(k.level[0]),
                                 std::to_string(k.level[1]), std::to_string(k.level[2]),
                                 cor::format_double(kFriction[k.level[0] > 0]),
                                 cor::format_double(kStiffness[k.level[1] > 0]),
                                 cor::format_double(kRestitution[k.level[2] > 0]),
                                 cor::format_double(k.summary.value("wall_time_coupled_s", 0.0))};
    std::printf("%3zu %5d %+3d %+3d %+3d", i + 1, table_case, k.level[0], k.level[1], k.level[2]);
    for (size_t r = 0; r < kResponses.size(); ++r) {
      const double v = k.summary.at(kResponses[r].key).get<double>();
      y[r].push_back(v);
      const double scale = kResponses[r].key == kCommonExpansion ? 1 / common_h0 : 1.0;
      se[r].push_back(scale * batch_standard_error(k.dir / "series.csv", kResponses[r].series_column, s.average_from));
      const double tv = thesis.count(kResponses[r].key) ? thesis.at(kResponses[r].key).same8_values[i] : NAN;
      row.push_back(cor::format_double(v)), row.push_back(cor::format_double(se[r].back()));
      row.push_back(cor::format_double(tv));
    }
    std::printf(" %10.3f %9.3f %12.4g %12.4g %10.1f |         %8.3f %12.4g %12.4g %9.1f\n", y[0][i], y[1][i], y[2][i],
                y[3][i], y[4][i], thesis.empty() ? NAN : thesis.at("bed_expansion_ratio").same8_values[i],
                thesis.empty() ? NAN : thesis.at("ke_translational_J").same8_values[i],
                thesis.empty() ? NAN : thesis.at("ke_rotational_J").same8_values[i],
                thesis.empty() ? NAN : thesis.at("dp_std_Pa").same8_values[i]);
    runs.add_row(row);
  }
  runs.save(s.out / "factorial_runs.csv");

  cor::CsvWriter effects({"response", "source", "A", "B", "D", "standard_error", "order", "signs"},
                         {"main effect = mean at +1 minus mean at -1; standard_error: of each of our effects, from the runs' "
                          "batch means (sqrt(sum se_i^2) / 4); thesis: Table 5.1 (all 32 runs, and the 8 with C = E = -1)"});
  std::printf("\nmain effects (mean at +1 minus mean at -1; +- one standard error of ours)\n%-20s %-14s %12s %12s %12s "
              "%10s   %-11s %s\n", "response", "source", "A", "B", "D", "+-", "order", "signs");
  std::vector<std::array<double, 3>> ours_all, thesis_all;
  std::vector<double> means, thesis_means;
  for (size_t r = 0; r < kResponses.size(); ++r) {
    const auto e = main_effects(levels, y[r]);
    ours_all.push_back(e);
    double m = 0;
    for (double v : y[r]) m += v / static_cast<double>(y[r].size());
    means.push_back(m);
    double se2 = 0;
    for (double x : se[r]) se2 += x * x;
    const double effect_se = std::sqrt(se2) / 4;
    auto print = [&](const std::string& source, const std::array<double, 3>& x, double err) {
      std::printf("%-20s %-14s %12.4g %12.4g %12.4g %10.2g   %-11s %s\n", kResponses[r].label.c_str(), source.c_str(), x[0],
                  x[1], x[2], err, order(x).c_str(), signs(x).c_str());
      effects.add_row({kResponses[r].key, source, cor::format_double(x[0]), cor::format_double(x[1]),
                       cor::format_double(x[2]), cor::format_double(err), order(x), signs(x)});
    };
    print("ours", e, effect_se);
    if (thesis.count(kResponses[r].key)) {
      const ThesisEffects& te = thesis.at(kResponses[r].key);
      print("thesis 32 runs", te.all32, NAN);
      print("thesis same 8", te.same8, NAN);
      thesis_all.push_back(te.all32);
      double tm = 0;
      for (double v : te.same8_values) tm += v / 8;
      thesis_means.push_back(tm);
    }
  }
  effects.save(s.out / "factorial_effects.csv");
  plot_effects(s.out / "factorial_effects.png", ours_all, thesis_all, means, thesis_means);
  if (!thesis.empty()) {
    const auto& te = thesis.at("bed_expansion_ratio").all32;
    for (size_t r = 0; r < 2; ++r) {
      const auto& ours = ours_all[r];
      std::printf("\n%s: thesis %s (%s), ours %s (%s): signs %s, order %s", kResponses[r].label.c_str(), order(te).c_str(),
                  signs(te).c_str(), order(ours).c_str(), signs(ours).c_str(),
                  signs(te) == signs(ours) ? "agree" : "differ", order(te) == order(ours) ? "agrees" : "differs");
    }
    std::printf("\ncommon h0 = %.5f m (mean settled height of the eight runs)\n", common_h0);
  }
  std::printf("wrote %s, %s, %s\n", (s.out / "factorial_runs.csv").c_str(), (s.out / "factorial_effects.csv").c_str(),
              (s.out / "factorial_effects.png").c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Settings s;
  s.case_file = fs::path(COR_SOURCE_DIR) / "data_samples/dem/spouted_small.json";
  s.out = "out/bench/cfd_factorial";
  s.table = fs::path(COR_SOURCE_DIR) / "../shared/spec/tables/factorial_table_5_1.csv";
  CLI::App app("2^3 factorial (A friction, B stiffness, D restitution) on the reduced spouted bed vs Table 5.1");
  app.add_option("--case", s.case_file, "CFD-DEM case")->check(CLI::ExistingFile);
  app.add_option("--out", s.out, "output folder (one run_K folder per corner)");
  app.add_option("--duration", s.duration, "coupled time per run, s")->capture_default_str();
  app.add_option("--average-from", s.average_from, "averaging window start, s")->capture_default_str();
  app.add_option("--settle", s.settle, "DEM-only time before the gas (re-settling at the corner's stiffness), s")
      ->capture_default_str();
  app.add_option("--jobs", s.jobs, "runs at a time (processes)")->check(CLI::Range(1, 8))->capture_default_str();
  app.add_option("--max-dem-steps", s.max_dem_steps, "most DEM steps per gas step (adaptive below it)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--table", s.table, "Table 5.1 CSV");
  app.add_flag("!--walls-follow", s.walls_held,
               "the factors change the wall contacts too (default: walls held at mu 0.1, e 0.97)");
  CLI11_PARSE(app, argc, argv);
  try {
    if (!(s.average_from >= 0 && s.average_from < s.duration)) throw cor::UsageError("--average-from must lie in [0, --duration)");
    return run(s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_cfd_factorial: %s\n", e.what());
    return 1;
  }
}

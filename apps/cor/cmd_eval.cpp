// cor eval: the law's e at given speeds, as CSV on stdout (v_mps,e,...); band and warnings on stderr.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "cor/common/strings.hpp"
#include "cor/fitting/law.hpp"

namespace {

struct EvalArgs {
  std::string table, pair, temperature_material, materials, model = "law";
  std::optional<double> E_star, temperature_K, diameter_mm;
  std::vector<double> speeds;
  bool strict = false;
};

struct PairMaterials {
  std::string particle, plate;
};

PairMaterials split_pair(const std::string& text) {
  const auto parts = cor::split(text, ':');
  if (parts.size() != 2 || parts[0].empty() || parts[1].empty()) throw cor::UsageError("--pair must be PARTICLE:PLATE, got '" + text + "'");
  return {parts[0], parts[1]};
}

void check_args(const EvalArgs& a) {
  if (a.E_star.has_value() == !a.pair.empty()) throw cor::UsageError("give exactly one of --E-star and --pair");
  if (a.speeds.empty()) throw cor::UsageError("--v needs at least one speed");
  if (a.model != "law" && a.model != "thornton" && a.model != "both") throw cor::UsageError("--model must be law, thornton or both");
  if (a.model != "law" && (a.pair.empty() || !a.diameter_mm)) throw cor::UsageError("--model thornton needs --pair and --diameter-mm");
  if (a.temperature_K && a.temperature_material.empty() && a.pair.empty())
    throw cor::UsageError("--temperature-K with --E-star needs --temperature-material");
}

void run_eval(const EvalArgs& a) {
  using namespace cor::fitting;
  check_args(a);
  MaterialDatabase materials = MaterialDatabase::bundled();
  if (!a.materials.empty()) materials.merge(MaterialDatabase::load(a.materials));
  const RestitutionLaw law(a.table.empty() ? CoefficientTable::thesis_default() : CoefficientTable::load_json(a.table),
                           LawOptions{.strict = a.strict});
  double E_star = a.E_star.value_or(0);
  std::string temperature_material = a.temperature_material;
  std::optional<ThorntonPair> thornton;
  const PairLaw* pair_law = nullptr;
  if (!a.pair.empty()) {
    const PairMaterials p = split_pair(a.pair);
    pair_law = law.table().pair(p.particle, p.plate);
    E_star = effective_modulus_GPa(materials.get(p.particle), materials.get(p.plate));
    if (temperature_material.empty()) temperature_material = law.table().temperature_material_for(p.particle, p.plate);
    if (a.diameter_mm) thornton = thornton_sphere_on_plate(materials.get(p.particle), materials.get(p.plate), *a.diameter_mm * 1e-3);
  }
  const bool with_law = a.model != "thornton", with_thornton = a.model != "law";
  std::vector<std::string> header = {"v_mps", "e"};
  if (with_law) header.insert(header.end(), {"e0", "temperature_factor", "band"});
  if (a.model == "both") header.push_back("e_thornton");
  cor::CsvWriter csv(header);
  std::uint32_t all_warnings = 0;
  int band = -1;
  for (double v : a.speeds) {
    std::vector<std::string> row = {cor::format_double(v)};
    const double e_th = with_thornton ? thornton_cor(v, thornton->v_yield_mps()) : 0;
    if (with_law) {
      const Evaluation ev = law.evaluate(v, E_star, a.temperature_K, temperature_material, pair_law);
      all_warnings |= ev.warnings, band = ev.band_index;
      row.insert(row.end(), {cor::format_double(ev.e), cor::format_double(ev.e0), cor::format_double(ev.temperature_factor),
                             std::to_string(ev.band_index + 1)});
      for (const auto& w : describe_warnings(ev.warnings)) std::fprintf(stderr, "cor eval: warning: v=%g m/s: %s\n", v, w.c_str());
    } else {
      row.push_back(cor::format_double(e_th));
    }
    if (a.model == "both") row.push_back(cor::format_double(e_th));
    csv.add_row(row);
  }
  std::cout << csv.str();
  if (with_law) {
    const Band& b = law.table().bands[static_cast<size_t>(band)];
    std::fprintf(stderr, "cor eval: E* = %s GPa, band %d (%s, %s] GPa%s%s\n", cor::format_sig(E_star, 6).c_str(), band + 1,
                 cor::format_sig(b.E_star_lo_GPa).c_str(), cor::format_sig(b.E_star_hi_GPa).c_str(),
                 a.temperature_K ? (", temperature factor of '" + temperature_material + "'").c_str() : "",
                 (all_warnings & kEStarOutsideBands) ? " (nearest band: E* is outside every band)" : "");
    if (pair_law && pair_law->own)
      std::fprintf(stderr, "cor eval: the table has this pair's own law (fitted on %s-%s m/s): used instead of the band's\n",
                   pair_law->fitted_v_mps ? cor::format_sig(pair_law->fitted_v_mps->lo, 3).c_str() : "?",
                   pair_law->fitted_v_mps ? cor::format_sig(pair_law->fitted_v_mps->hi, 3).c_str() : "?");
  }
  if (thornton) std::fprintf(stderr, "cor eval: Thornton v_Y = %s m/s\n", cor::format_sig(thornton->v_yield_mps(), 4).c_str());
}

}  // namespace

void register_eval(CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand("eval", "evaluate the restitution law e(v, E*, T) (CSV on stdout)");
  cmd->add_option("--table", a->table, "coefficient table JSON (default: the thesis's Tables 6.2/6.3)");
  cmd->add_option("--E-star", a->E_star, "effective modulus E* in GPa");
  cmd->add_option("--pair", a->pair, "PARTICLE:PLATE from the material database (E* by Eq. 61)");
  cmd->add_option("--v", a->speeds, "impact speeds in m/s, comma separated")->delimiter(',')->required();
  cmd->add_option("--temperature-K", a->temperature_K, "temperature in K (Eq. 67)");
  cmd->add_option("--temperature-material", a->temperature_material, "material whose A1/A2 apply (default with --pair: the documented rule)");
  cmd->add_option("--model", a->model, "law, thornton or both")->capture_default_str();
  cmd->add_option("--diameter-mm", a->diameter_mm, "particle diameter for Thornton's model");
  cmd->add_option("--materials", a->materials, "extra material database CSV");
  cmd->add_flag("--strict", a->strict, "refuse to evaluate outside the table's data instead of warning");
  cmd->callback([a] { run_eval(*a); });
}

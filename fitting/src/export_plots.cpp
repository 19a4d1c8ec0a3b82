// One PNG per band (points with error bars, the fitted law per pair, Thornton's curve per pair) and
// one for the temperature factors (measured e/e0 against T, the fitted factor).
#include <algorithm>
#include <cmath>
#include <map>

#include "cor/common/plot.hpp"
#include "cor/common/strings.hpp"
#include "cor/fitting/export.hpp"

namespace cor::fitting {

namespace {

constexpr int kCurvePoints = 120;

std::string pair_label(const PairReport& p) { return p.particle + "/" + p.plate + " E*=" + format_sig(p.E_star_GPa, 4); }

void plot_band(const FitResult& r, size_t k, const std::filesystem::path& path) {
  const Band& band = r.table.bands[k];
  Plot plot("Band " + std::to_string(k + 1) + ": " + format_sig(band.E_star_lo_GPa, 4) + " < E* <= " +
                format_sig(band.E_star_hi_GPa, 4) + " GPa (" + r.bands[k].status + "); dashed: Thornton",
            "impact speed v (m/s)", "coefficient of restitution e");
  double v_max = 0;
  for (const auto& p : r.points)
    if (p.band == static_cast<int>(k)) v_max = std::max(v_max, p.row->v_impact_mps);
  v_max = std::max(1.0, 1.1 * v_max);
  size_t colour = 0;
  for (const auto& pair : r.pairs) {
    if (pair.band != static_cast<int>(k) || pair.temperature_K) continue;
    std::vector<double> x, y, err;
    for (const auto& p : r.points)
      if (p.row->particle == pair.particle && p.row->plate == pair.plate && p.row->E_star_GPa == pair.E_star_GPa &&
          p.e_model == band.e0(p.row->v_impact_mps, p.row->E_star_GPa))
        x.push_back(p.row->v_impact_mps), y.push_back(p.row->cor), err.push_back(p.row->cor_std);
    std::vector<double> cv, ce, te;
    for (int i = 0; i <= kCurvePoints; ++i) {
      const double v = v_max * i / kCurvePoints;
      cv.push_back(v), ce.push_back(band.e0(v, pair.E_star_GPa));
      te.push_back(std::isfinite(pair.thornton_v_yield_mps) ? thornton_cor(std::max(v, 1e-9), pair.thornton_v_yield_mps) : NAN);
    }
    const Rgb c = palette(colour++);
    plot.points(x, y, c, pair_label(pair), err).line(cv, ce, c);
    if (std::isfinite(pair.thornton_v_yield_mps)) plot.line(cv, te, c, "", 1, true);
  }
  plot.x_range(0, v_max).y_range(0, 1.05).save_png(path);
}

void plot_temperature(const FitResult& r, const std::filesystem::path& path) {
  Plot plot("Temperature factor -A1 ln(T/T_melt) + A2: measured e/e0 and fit", "temperature T (K)", "e / e0");
  size_t colour = 0;
  for (const auto& f : r.table.temperature) {
    std::vector<double> x, y, err;
    for (const auto& p : r.points) {
      if (p.row->particle != f.material || !p.row->temperature_K) continue;
      const double e0 = r.table.bands[static_cast<size_t>(p.band)].e0(p.row->v_impact_mps, p.row->E_star_GPa);
      x.push_back(*p.row->temperature_K), y.push_back(p.row->cor / e0), err.push_back(p.row->cor_std / e0);
    }
    if (x.empty()) continue;
    const double lo = *std::min_element(x.begin(), x.end()) - 20, hi = *std::max_element(x.begin(), x.end()) + 20;
    std::vector<double> cx, cy;
    for (int i = 0; i <= kCurvePoints; ++i) cx.push_back(lo + (hi - lo) * i / kCurvePoints), cy.push_back(f.factor(cx.back()));
    const Rgb c = palette(colour++);
    plot.points(x, y, c, f.material + " (T_melt " + format_sig(f.T_melt_K, 4) + " K)", err, 2).line(cx, cy, c);
  }
  plot.save_png(path);
}

}  // namespace

void write_fit_plots(const FitResult& r, const std::filesystem::path& dir) {
  for (size_t k = 0; k < r.table.bands.size() && k < r.bands.size(); ++k)
    if (r.bands[k].pairs > 0) plot_band(r, k, dir / ("band_" + std::to_string(k + 1) + ".png"));
  if (std::any_of(r.temperature.begin(), r.temperature.end(), [](const TemperatureReport& t) { return t.status == "fitted"; }))
    plot_temperature(r, dir / "temperature.png");
}

}  // namespace cor::fitting

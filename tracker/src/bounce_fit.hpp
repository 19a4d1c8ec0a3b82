#pragma once
// One fit of a whole bounce (internal to the tracker): the flight before and the flight after, joined
// at the contact, y(t) = y_c + v_in (t - t_c) + a_in (t - t_c)^2 / 2 before t_c and
// y_c - v_out (t - t_c) + a_out (t - t_c)^2 / 2 after (image y down, speeds positive). The contact time
// t_c is fitted too, so the contact height needs neither a plate line nor the particle's radius, and
// its uncertainty is in the covariance of v_in and v_out.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "cor/tracker/ballistic.hpp"

namespace cor::tracker {

enum class BounceAccel {
  separate,  // each flight its own acceleration (air drag differs falling and rising)
  shared,    // one for both (few frames per flight)
  fixed,     // known (gravity with a known scale)
};

struct BounceFit {
  double t_c = 0, y_c = 0, v_in = 0, v_out = 0, a_in = 0, a_out = 0;
  double v_in_std = 0, v_out_std = 0, t_c_std = 0, y_c_std = 0, a_in_std = 0;
  double cor = 0, cor_std = 0;
  double sigma_px = 0;        // residual standard deviation
  double misfit_factor = 1;  // how much correlated residuals widened the errors
  int points = 0, parameters = 0;
};

// The joined flights' row at time t: y(t) above, the falling flight before t_c, the rising one after.
inline double joined_flights_row(double t_c, double y_c, double v_in, double a_in, double v_out, double a_out, double t) {
  const double tau = t - t_c;
  return tau < 0 ? y_c + v_in * tau + 0.5 * a_in * tau * tau : y_c - v_out * tau + 0.5 * a_out * tau * tau;
}

// `fixed_accel` is used with BounceAccel::fixed. Needs parameters + 2 points at least; t_c is sought
// between the last point before and the first after. Standard errors are scaled to one-sigma coverage
// for the fit's degrees of freedom (Student's t).
std::optional<BounceFit> fit_bounce(const std::vector<FitPoint>& before, const std::vector<FitPoint>& after,
                                    BounceAccel accel, double fixed_accel = 0);

}  // namespace cor::tracker

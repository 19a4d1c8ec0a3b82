#pragma once
// The measured bounce that is a rendered drop's true bounce: the one whose impact lies within two frames.
#include <cmath>

#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"

namespace cor::test {

inline const tracker::Bounce* matching(const tracker::TrackResult& r, const tracker::TruthBounce& t, double fps) {
  for (const auto& b : r.bounces)
    if (b.measured && std::abs(b.t_impact_s - t.t_s) < 2 / fps) return &b;
  return nullptr;
}

}  // namespace cor::test

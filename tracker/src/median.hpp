#pragma once
// The median of a sample (the upper one for an even count), by partial sorting (internal to the tracker).
#include <algorithm>
#include <optional>
#include <vector>

namespace cor::tracker {

// Reorders `values`; T{} when empty.
template <typename T>
T median_in_place(std::vector<T>& values) {
  if (values.empty()) return T{};
  const auto mid = values.begin() + static_cast<long>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

// Nothing when empty.
template <typename T>
std::optional<T> median_of(std::vector<T> values) {
  if (values.empty()) return std::nullopt;
  return median_in_place(values);
}

}  // namespace cor::tracker

#pragma once
// CLI11's numeric range checks (CLI::PositiveNumber, CLI::NonNegativeNumber) print their bounds with
// std::to_string: `--fps -4000` answered "not in range 0.000000 to 1797...(309 digits).000000". Every
// option of the program that uses them gets a check that states the rule and prints the value with the
// shared formatter (cor::format_sig) instead; main() applies it to all subcommands at once.
#include <CLI/CLI.hpp>
#include <cmath>
#include <string>

#include "cor/common/strings.hpp"

namespace cor_cli {

inline std::string shown(const std::string& input) {
  double x = 0;
  if (CLI::detail::lexical_cast(input, x) && std::isfinite(x)) return cor::format_sig(x, 6);
  return "'" + (input.size() > 40 ? input.substr(0, 40) + "..." : input) + "'";
}

// CLI11 2.1 gives those checks no name, only the description "POSITIVE" / "NONNEGATIVE".
inline CLI::Validator* find_check(CLI::Option& option, const char* description) {
  for (int i = 0;; ++i) {
    try {
      CLI::Validator* v = option.get_validator(i);
      if (v->get_description() == description) return v;
    } catch (const CLI::OptionNotFound&) {
      return nullptr;
    }
  }
}

inline void replace_check(CLI::Option& option, const char* name, bool strictly_positive) {
  CLI::Validator* check = find_check(option, name);
  if (!check) return;
  check->operation([strictly_positive](std::string& input) -> std::string {
    double x = 0;
    const bool number = CLI::detail::lexical_cast(input, x) && std::isfinite(x);
    if (number && (strictly_positive ? x > 0 : x >= 0)) return {};
    return std::string("must be a number ") + (strictly_positive ? "> 0" : ">= 0") + ", got " + shown(input);
  });
  check->description(strictly_positive ? "(> 0)" : "(>= 0)");
}

inline void use_readable_number_checks(CLI::App& app) {
  for (CLI::Option* option : app.get_options()) {
    replace_check(*option, "POSITIVE", true);
    replace_check(*option, "NONNEGATIVE", false);
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) use_readable_number_checks(*sub);
}

}  // namespace cor_cli

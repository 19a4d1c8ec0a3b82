#pragma once
// Errors that name the thing and the reason. The program maps them to exit statuses:
// UsageError -> 2 (the command line was wrong), Error -> 1 (the input or the run failed).
#include <stdexcept>
#include <string>

namespace cor {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct UsageError : Error {
  using Error::Error;
};

// A library's setting is wrong. `setting` names it as the library's options do ("fps",
// "detect.plate_y_px"); a program that knows which of its flags sets it says so instead
// ("--plate-y: ..."). The message alone reads "setting: reason".
struct SettingError : UsageError {
  SettingError(std::string setting_name, std::string why)
      : UsageError(setting_name + ": " + why), setting(std::move(setting_name)), reason(std::move(why)) {}
  std::string setting, reason;
};

}  // namespace cor

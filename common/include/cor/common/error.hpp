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

}  // namespace cor

#pragma once
#include <string>
#include <string_view>
#include <vector>

namespace cor {

std::vector<std::string> split(std::string_view text, char sep);
std::string trim(std::string_view text);

// Parses a whole field as a number; `what` names the field in the error message.
double parse_double(std::string_view text, std::string_view what);
long parse_long(std::string_view text, std::string_view what);
std::vector<double> parse_double_list(std::string_view text, std::string_view what);

// Shortest text that reads back to the same double ("%.17g" trimmed); NaN as "nan".
std::string format_double(double value);
// Fixed number of significant digits, for tables people read.
std::string format_sig(double value, int digits = 4);

// "frame2" < "frame10": digit runs compare by value.
bool natural_less(std::string_view a, std::string_view b);

// The value of the last run of digits in `name`, or -1 if there is none.
long last_number_in(std::string_view name);

}  // namespace cor

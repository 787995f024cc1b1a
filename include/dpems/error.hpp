#pragma once
/// \file error.hpp
/// Exceptions thrown by dpems. Every message has the form
/// "dpems: <where>: expected <what was expected>, got <what was found>. Hint: <what to do>".

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace dpems {

/// Malformed input detected before or while setting up a solve (a user error).
class InvalidInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A model broke its contract at run time (NaN or infinite result for a feasible point), or a
/// resource limit was hit.
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {

/// Shortest round-trip-ish rendering of a double for messages ("0.55", "1e+10", "nan").
inline std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

/// v to `digits` significant digits ("0.1631", "5.04").
inline std::string num(double v, int digits) {
  if (!std::isfinite(v)) return num(v);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

inline std::string num(std::size_t v) { return std::to_string(v); }

/// Builds the house-style message.
inline std::string message(const std::string& where, const std::string& expected,
                           const std::string& got, const std::string& hint) {
  std::string m = std::string("dpems: ") + where + ": expected " + expected + ", got " + got + ".";
  if (!hint.empty()) m += std::string(" Hint: ") + hint;
  return m;
}

[[noreturn]] inline void fail_input(const std::string& where, const std::string& expected,
                                    const std::string& got, const std::string& hint) {
  throw InvalidInput(message(where, expected, got, hint));
}

}  // namespace detail
}  // namespace dpems

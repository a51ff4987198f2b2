#pragma once
// Number text for the writers: shortest round-trip text for doubles (CSV, Matlab,
// export formats), and the run log's values at their column's resolution.

#include <charconv>
#include <cmath>
#include <string>
#include <string_view>

namespace imucal::detail {

// Appends the shortest text that std::from_chars reads back bit-exactly
// ("250", "0.004", "-0", "1e-05"). NaN appends `nan_text`. Returns false (and
// appends nothing) for ±Inf, which the formats cannot hold.
inline bool append_number(std::string& out, double v, std::string_view nan_text = {}) {
  if (std::isnan(v)) {
    out.append(nan_text);
    return true;
  }
  if (std::isinf(v)) return false;
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
  return true;
}

// Below 2^53 every integer is a double, and so is every n·10^-d that rounding to d
// decimals produces; a value beyond that at a resolution has nothing left to round.
inline constexpr double kExactIntegerLimit = 9007199254740992.0;
inline constexpr int kMaxDecimals = 15;

// `v` rounded to `decimals` (0..kMaxDecimals) decimal places: the double nearest to
// n·10^-decimals for the nearest integer n (n / 10^decimals is one correctly rounded
// division of two exact doubles); a zero as it is ("-0" stays), +0 for a non-zero value
// that rounds to zero (no "-0" from -0.0004).
// False (and `out` untouched) when `v` is not finite, `decimals` out of range, or |n|
// would reach 2^53.
inline bool round_to_decimals(double v, int decimals, double& out) noexcept {
  constexpr double kPow10[kMaxDecimals + 1] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                               1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  if (!std::isfinite(v) || decimals < 0 || decimals > kMaxDecimals) return false;
  const double scale = kPow10[decimals];
  const double n = std::round(v * scale);
  if (!(std::abs(n) < kExactIntegerLimit)) return false;
  out = v == 0 ? v : n == 0 ? 0.0 : n / scale;
  return true;
}

// A run-log value. With `decimals` >= 0, rounded to that many decimal places and
// written in the shortest fixed-notation text that reads back exactly to the rounded
// value ("0.004" for 0.0040000000000000036, "25.33", "0.00001", "101325"). With
// decimals < 0 (or a value too large to round), bit-exactly as append_number() does,
// except that an integer below 2^53 is written in full ("100000", not "1e+05").
// NaN appends nothing; false (nothing appended) for ±Inf.
inline bool append_log_number(std::string& out, double v, int decimals) {
  if (std::isnan(v)) return true;
  if (std::isinf(v)) return false;
  double r = v;
  const bool rounded = decimals >= 0 && round_to_decimals(v, decimals, r);
  if (!rounded && !(std::abs(v) < kExactIntegerLimit && v == std::trunc(v))) return append_number(out, v);
  // Fixed notation of a value below 2^53 with at most 15 decimals: a sign, up to 16
  // digits before the point, the point and up to 15 after it.
  char buf[48];
  const auto res = std::to_chars(buf, buf + sizeof buf, r, std::chars_format::fixed);
  out.append(buf, res.ptr);
  return true;
}

}  // namespace imucal::detail

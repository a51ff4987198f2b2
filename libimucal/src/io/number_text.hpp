#pragma once
// Shortest round-trip text for doubles, shared by the CSV and Matlab writers.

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

}  // namespace imucal::detail

#pragma once
// Pieces shared by the run-log reader, the writers and the Matlab export.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <imucal/run_log.hpp>

namespace imucal::detail {

inline constexpr std::string_view kLogFormat = "gimbal-log/1";

struct RunLogAccess {
  static void assign(RunLog& log, std::vector<std::string> names, std::vector<RunLog::Column> data,
                     std::size_t rows) {
    log.names_ = std::move(names);
    log.data_ = std::move(data);
    log.rows_ = rows;
  }
  static const std::vector<RunLog::Column>& data(const RunLog& log) { return log.data_; }
};

// Output position → index into `names`: standard columns in standard order, then
// the rest in their given order.
std::vector<std::size_t> output_order(const std::vector<std::string>& names);

// Throws std::invalid_argument for names the reader would not read back: none,
// empty, ',', CR/LF, blanks at the ends, duplicates, or a first header field
// (names[order[0]]) that starts with '#' or is a number.
void check_column_names(const std::vector<std::string>& names,
                        const std::vector<std::size_t>& order);
// Throws std::invalid_argument for a key with blanks, ':' or CR/LF, or a value with CR/LF.
void check_meta(std::string_view key, std::string_view value);

// `# format: gimbal-log/1`, the other metadata, the header line.
void append_preamble(std::string& out, const std::vector<std::pair<std::string, std::string>>& metadata,
                     const std::vector<std::string>& names, const std::vector<std::size_t>& order);
void append_comment(std::string& out, std::string_view key, std::string_view value);

// Per output position (`order`), the decimals its column is written with
// (log_column_decimals(), -1 for none).
std::vector<int> output_decimals(const std::vector<std::string>& names, const std::vector<std::size_t>& order);

// One data line; `value(i)` gives the value of input column i, written with
// append_log_number() at decimals[k] for output position k. Returns the input index
// of a ±Inf value (out is then left as it was), or nullopt.
template <class Value>
std::optional<std::size_t> append_row(std::string& out, const std::vector<std::size_t>& order,
                                      const std::vector<int>& decimals, Value&& value);

// True when the whole of `s` is a number from_chars accepts (used to spot a missing header).
bool parses_as_number(std::string_view s);

}  // namespace imucal::detail

#include "number_text.hpp"

template <class Value>
std::optional<std::size_t> imucal::detail::append_row(std::string& out,
                                                      const std::vector<std::size_t>& order,
                                                      const std::vector<int>& decimals, Value&& value) {
  const std::size_t start = out.size();
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k) out.push_back(',');
    if (!append_log_number(out, value(order[k]), decimals[k])) {
      out.resize(start);
      return order[k];
    }
  }
  // One column and no value: the empty line would read back as no row at all.
  if (order.size() == 1 && out.size() == start) return order[0];
  out.push_back('\n');
  return std::nullopt;
}

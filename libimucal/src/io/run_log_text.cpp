#include "run_log_text.hpp"

#include <charconv>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

namespace imucal::detail {

std::vector<std::size_t> output_order(const std::vector<std::string>& names) {
  std::unordered_map<std::string_view, std::size_t> index;
  index.reserve(names.size());
  for (std::size_t i = 0; i < names.size(); ++i) index.emplace(names[i], i);
  std::vector<std::size_t> order;
  order.reserve(names.size());
  std::vector<bool> placed(names.size(), false);
  for (std::string_view s : standard_columns())
    if (auto it = index.find(s); it != index.end()) {
      order.push_back(it->second);
      placed[it->second] = true;
    }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (!placed[i]) order.push_back(i);
  return order;
}

std::vector<int> output_decimals(const std::vector<std::string>& names, const std::vector<std::size_t>& order) {
  std::vector<int> out;
  out.reserve(order.size());
  for (const std::size_t i : order) out.push_back(log_column_decimals(names[i]).value_or(-1));
  return out;
}

bool parses_as_number(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}

void check_column_names(const std::vector<std::string>& names,
                        const std::vector<std::size_t>& order) {
  if (names.empty()) throw std::invalid_argument("run log: no columns to write");
  std::unordered_set<std::string_view> seen;
  for (const auto& n : names) {
    auto bad = [&](const char* why) {
      throw std::invalid_argument("run log: column name \"" + n + "\" " + why);
    };
    if (n.empty()) throw std::invalid_argument("run log: empty column name");
    if (n.find_first_of(",\r\n") != std::string::npos) bad("holds ',', CR or LF");
    if (n.front() == ' ' || n.front() == '\t' || n.back() == ' ' || n.back() == '\t')
      bad("has leading or trailing blanks");
    if (!seen.insert(n).second) bad("appears twice");
  }
  // Only the header's first field decides whether a line is a comment or data.
  const std::string& first = names[order.at(0)];
  if (first.front() == '#')
    throw std::invalid_argument("run log: first column name \"" + first + "\" starts with '#'");
  if (parses_as_number(first))
    throw std::invalid_argument("run log: first column name \"" + first + "\" is a number");
}

void check_meta(std::string_view key, std::string_view value) {
  if (key.empty()) throw std::invalid_argument("run log: empty metadata key");
  if (key.find_first_of(" \t:\r\n") != std::string_view::npos)
    throw std::invalid_argument("run log: metadata key \"" + std::string(key) +
                                "\" holds a blank, ':' or a line break");
  if (value.find_first_of("\r\n") != std::string_view::npos)
    throw std::invalid_argument("run log: metadata value of \"" + std::string(key) +
                                "\" holds a line break");
}

void append_comment(std::string& out, std::string_view key, std::string_view value) {
  out += "# ";
  out += key;
  out += ':';
  if (!value.empty()) {
    out += ' ';
    out += value;
  }
  out += '\n';
}

void append_preamble(std::string& out,
                     const std::vector<std::pair<std::string, std::string>>& metadata,
                     const std::vector<std::string>& names,
                     const std::vector<std::size_t>& order) {
  check_column_names(names, order);
  for (const auto& [k, v] : metadata) check_meta(k, v);
  append_comment(out, "format", kLogFormat);
  for (const auto& [k, v] : metadata)
    if (k != "format") append_comment(out, k, v);
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k) out.push_back(',');
    out += names[order[k]];
  }
  out.push_back('\n');
}

}  // namespace imucal::detail

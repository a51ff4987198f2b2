#include <imucal/json_error.hpp>

#include <algorithm>
#include <string>

namespace imucal {

std::unexpected<Error> invalid_json(std::string_view what, std::size_t byte, std::string_view text,
                                    std::string_view file) {
  std::size_t line = 1, column = 1;
  const std::size_t stop = std::min<std::size_t>(byte ? byte - 1 : 0, text.size());
  for (std::size_t i = 0; i < stop; ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  if (auto p = what.find(": ", what.find("column")); p != std::string_view::npos) what = what.substr(p + 2);
  return fail(Errc::parse_error, "invalid JSON: " + std::string(what), std::string(file), line, column);
}

std::unexpected<Error> invalid_json(std::string_view what, std::string_view file) {
  if (auto p = what.find("] "); p != std::string_view::npos) what = what.substr(p + 2);
  return fail(Errc::parse_error, "invalid JSON: " + std::string(what), std::string(file));
}

}  // namespace imucal

#pragma once
// The Error a reader of a JSON file returns when nlohmann-json's parse throws, so
// every JSON reader (calibration files, the virtual gimbal's config) reports a broken
// file the same way: "file:line:column: invalid JSON: reason". The parser's type stays
// out of this header: pass what the caught exception carries.
//
//   try { j = json::parse(text); }
//   catch (const json::parse_error& e) { return imucal::invalid_json(e.what(), e.byte, text, file); }
//   catch (const json::exception& e) { return imucal::invalid_json(e.what(), file); }

#include <cstddef>
#include <expected>
#include <string_view>

#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

// A json::parse_error: Errc::parse_error, "invalid JSON: <reason>" (the parser's
// "[json.exception…] parse error at line…, column…: " prefix dropped), at the line and
// column in `text` of byte `byte` (1-based, as parse_error::byte counts; 0 is line 1,
// column 1).
IMUCAL_EXPORT std::unexpected<Error> invalid_json(std::string_view what, std::size_t byte, std::string_view text,
                                                  std::string_view file);

// Any other json::exception thrown while parsing (out_of_range 406: a number too large
// for a double): Errc::parse_error, "invalid JSON: <reason>" in `file`, no position.
IMUCAL_EXPORT std::unexpected<Error> invalid_json(std::string_view what, std::string_view file);

}  // namespace imucal

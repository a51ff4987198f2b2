#pragma once
// Errors for expected runtime failures, shared by libimucal and libgimbal so a
// caller switches on one type (file parse errors, link errors, device NACKs).

#include <expected>
#include <string>
#include <system_error>

#include <imucal/export.hpp>

namespace imucal {

enum class Errc {
  ok = 0,
  io_error,          // open/read/write failed (errno in the message)
  parse_error,       // malformed file content; Error::file/line/column say where
  invalid_data,      // well-formed but unusable (missing columns, too few samples)
  unsupported,       // format version or feature not supported
  timeout,           // no answer within the deadline
  link_lost,         // hangup, cable pulled, device vanished
  crc_error,         // frame failed its checksum
  device_nack,       // device reported an error
  unavailable,       // the OS or hardware lacks the facility (no AF_CAN, no USB device)
  busy,              // back-pressure (ENOBUFS, full buffer)
  cancelled,         // interrupted by the user (signal)
};

IMUCAL_EXPORT const char* to_string(Errc e) noexcept;
IMUCAL_EXPORT const std::error_category& error_category() noexcept;
inline std::error_code make_error_code(Errc e) noexcept {
  return {static_cast<int>(e), error_category()};
}

// What went wrong, and where. `line`/`column` are 1-based; 0 means "not applicable".
struct Error {
  Errc code = Errc::ok;
  std::string message;
  std::string file;
  std::size_t line = 0;
  std::size_t column = 0;

  // "file:line:column: message" (the parts that are known), as compilers print it.
  IMUCAL_EXPORT std::string what() const;
};

template <class T>
using Result = std::expected<T, Error>;

inline std::unexpected<Error> fail(Errc code, std::string message, std::string file = {},
                                   std::size_t line = 0, std::size_t column = 0) {
  return std::unexpected<Error>(Error{code, std::move(message), std::move(file), line, column});
}

}  // namespace imucal

template <>
struct std::is_error_code_enum<imucal::Errc> : std::true_type {};

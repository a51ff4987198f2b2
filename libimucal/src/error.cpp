#include <imucal/error.hpp>

namespace imucal {

const char* to_string(Errc e) noexcept {
  switch (e) {
    case Errc::ok: return "ok";
    case Errc::io_error: return "I/O error";
    case Errc::parse_error: return "parse error";
    case Errc::invalid_data: return "invalid data";
    case Errc::unsupported: return "unsupported";
    case Errc::timeout: return "timeout";
    case Errc::link_lost: return "link lost";
    case Errc::crc_error: return "CRC error";
    case Errc::device_nack: return "device NACK";
    case Errc::unavailable: return "unavailable";
    case Errc::busy: return "busy";
    case Errc::cancelled: return "cancelled";
  }
  return "unknown error";
}

namespace {
class Category final : public std::error_category {
 public:
  const char* name() const noexcept override { return "gimbalcal"; }
  std::string message(int ev) const override { return to_string(static_cast<Errc>(ev)); }
};
}  // namespace

const std::error_category& error_category() noexcept {
  static const Category category;
  return category;
}

std::string Error::what() const {
  std::string out;
  if (!file.empty()) {
    out += file;
    if (line) {
      out += ':' + std::to_string(line);
      if (column) out += ':' + std::to_string(column);
    }
    out += ": ";
  }
  out += message.empty() ? to_string(code) : message;
  return out;
}

}  // namespace imucal

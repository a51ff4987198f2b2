#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gimbal/zero_store.hpp>
#include <nlohmann/json.hpp>

namespace gimbal {

using imucal::Errc;

std::filesystem::path default_config_path(std::string_view file) {
  if (const char* x = std::getenv("XDG_CONFIG_HOME"); x && *x) return std::filesystem::path(x) / "gimbal-imucal" / file;
  if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".config" / "gimbal-imucal" / file;
  return std::filesystem::path(file);
}

imucal::Result<ZeroOffsets> read_zero_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return imucal::fail(Errc::io_error, "cannot open the zero file", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  const auto j = nlohmann::json::parse(ss.str(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return imucal::fail(Errc::parse_error, "not a JSON object", path.string());
  if (j.value("format", "") != "gimbal-zero/1")
    return imucal::fail(Errc::parse_error, "expected \"format\": \"gimbal-zero/1\"", path.string());
  ZeroOffsets z;
  for (auto [key, out] : {std::pair{"x_deg", &z.x_rad}, std::pair{"y_deg", &z.y_rad}}) {
    if (!j.contains(key)) continue;
    if (!j[key].is_number() || !std::isfinite(j[key].get<double>()))
      return imucal::fail(Errc::parse_error, std::string(key) + " must be a finite number", path.string());
    *out = j[key].get<double>() * kDegToRad;
  }
  return z;
}

imucal::Result<void> write_zero_file(const std::filesystem::path& path, const ZeroOffsets& zero,
                                     std::string_view updated_iso8601) {
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  nlohmann::ordered_json j;
  j["format"] = "gimbal-zero/1";
  j["x_deg"] = zero.x_rad * kRadToDeg;
  j["y_deg"] = zero.y_rad * kRadToDeg;
  j["updated"] = std::string(updated_iso8601);
  const auto tmp = std::filesystem::path(path.string() + ".tmp");
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) return imucal::fail(Errc::io_error, "cannot write the zero file", tmp.string());
    out << j.dump(2) << "\n";
    if (!out) return imucal::fail(Errc::io_error, "cannot write the zero file", tmp.string());
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) return imucal::fail(Errc::io_error, "cannot replace the zero file: " + ec.message(), path.string());
  return {};
}

}  // namespace gimbal

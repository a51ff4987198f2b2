#include <gimbal/imu_calibration_blob.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <fmt/format.h>
#include <gimbal/frame_codec.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/sensors.hpp>
#include <limits>

#include "codec/wire.hpp"

namespace gimbal {
namespace {

constexpr std::size_t kHeaderBytes = 4;
constexpr std::size_t kRecordBytes = 56;  // without G
constexpr std::size_t kGBytes = 36;
constexpr std::size_t kCrcBytes = 2;
constexpr std::uint8_t kFlagGSensitivity = 1;
constexpr std::size_t kMaxSensors = 8;

using Writer = detail::WireWriter<detail::ByteOrder::little>;
using Reader = detail::WireReader<detail::ByteOrder::little>;

void put_f32(Writer& w, float v) { w.u32(std::bit_cast<std::uint32_t>(v)); }
float get_f32(Reader& r) { return std::bit_cast<float>(r.u32()); }

// The value in float32, or nullopt when it is not finite or overflows it.
std::optional<float> to_f32(double v) {
  if (!std::isfinite(v) || std::abs(v) > static_cast<double>(std::numeric_limits<float>::max())) return std::nullopt;
  return static_cast<float>(v);
}

}  // namespace

std::array<float, 3> CalibrationBlob::apply(const BlobSensor& s, const std::array<float, 3>& raw,
                                            const std::array<float, 3>& f) noexcept {
  std::array<float, 3> out{};
  for (int i = 0; i < 3; ++i) {
    float v = s.b[i];
    for (int j = 0; j < 3; ++j) v += s.M[3 * i + j] * raw[j];
    if (s.has_g_sensitivity)
      for (int j = 0; j < 3; ++j) v += s.G[3 * i + j] * f[j];
    out[i] = v;
  }
  return out;
}

const BlobSensor* CalibrationBlob::find(std::uint8_t index) const noexcept {
  for (const BlobSensor& s : sensors)
    if (s.index == index) return &s;
  return nullptr;
}

imucal::Result<EncodedBlob> encode_calibration_blob(const imucal::Calibration& c) {
  using imucal::Errc;
  EncodedBlob out;
  const auto known = imucal::known_sensors();
  for (const auto& [name, sc] : c.sensors) {
    const imucal::SensorInfo* info = imucal::find_sensor(name);
    if (!info) {
      out.not_representable.push_back(fmt::format("{}: not one of the IMU's sensors, left out", name));
      continue;
    }
    BlobSensor s;
    s.index = static_cast<std::uint8_t>(info - known.data());
    const std::string si(imucal::si_unit(sc.kind));
    if (sc.unit == "normalised" && sc.kind == imucal::SensorKind::mag)
      s.unit = BlobUnit::normalised;
    else if (!sc.unit.empty() && sc.unit != si)
      return imucal::fail(Errc::invalid_data,
                          fmt::format("{}: unit \"{}\" cannot be stored in the IMU (it takes {}{})", name, sc.unit, si,
                                      sc.kind == imucal::SensorKind::mag ? " or normalised" : ""));
    const auto bad = [&](std::string_view what) {
      return imucal::fail(Errc::invalid_data, fmt::format("{}: {} is not finite or outside float32's range", name, what));
    };
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        const auto v = to_f32(sc.map.M(i, j));
        if (!v) return bad("M");
        s.M[static_cast<std::size_t>(3 * i + j)] = *v;
      }
      const auto v = to_f32(sc.map.b[i]);
      if (!v) return bad("b");
      s.b[static_cast<std::size_t>(i)] = *v;
    }
    const auto tau = to_f32(sc.time_offset_s);
    if (!tau) return bad("time_offset_s");
    s.time_offset_s = *tau;
    auto terms = imucal::sensor_terms(sc, name);
    if (!terms) return std::unexpected(terms.error());
    if (terms->g_sensitivity && !terms->g_sensitivity->isZero()) {
      s.has_g_sensitivity = true;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          const auto v = to_f32((*terms->g_sensitivity)(i, j));
          if (!v) return bad("g_sensitivity");
          s.G[static_cast<std::size_t>(3 * i + j)] = *v;
        }
    }
    if (terms->temperature)
      out.not_representable.push_back(
          fmt::format("{}: the temperature model is not stored (the IMU applies the model at its reference "
                      "temperature {:.1f} degC)",
                      name, terms->temperature->reference_c));
    if (terms->size_effect_m && !terms->size_effect_m->isZero())
      out.not_representable.push_back(
          fmt::format("{}: the size effect is not stored (it needs the rotation rate, which the IMU does not "
                      "correct with)",
                      name));
    out.blob.sensors.push_back(s);
  }
  if (out.blob.sensors.empty()) {
    std::string names;
    for (const auto& k : known) names += (names.empty() ? "" : ", ") + std::string(k.name);
    return imucal::fail(Errc::invalid_data, fmt::format("no sensor of the IMU in the calibration (it has {})", names));
  }
  std::sort(out.blob.sensors.begin(), out.blob.sensors.end(),
            [](const BlobSensor& a, const BlobSensor& b) { return a.index < b.index; });

  std::size_t size = kHeaderBytes + kCrcBytes;
  for (const BlobSensor& s : out.blob.sensors) size += kRecordBytes + (s.has_g_sensitivity ? kGBytes : 0);
  out.bytes.assign(size, 0);
  Writer w(out.bytes);
  w.u8('G'), w.u8('C'), w.u8(kCalibrationBlobVersion), w.u8(static_cast<std::uint8_t>(out.blob.sensors.size()));
  for (const BlobSensor& s : out.blob.sensors) {
    w.u8(s.index), w.u8(static_cast<std::uint8_t>(s.unit)), w.u8(s.has_g_sensitivity ? kFlagGSensitivity : 0), w.u8(0);
    for (float v : s.M) put_f32(w, v);
    for (float v : s.b) put_f32(w, v);
    put_f32(w, s.time_offset_s);
    if (s.has_g_sensitivity)
      for (float v : s.G) put_f32(w, v);
  }
  w.u16(crc16_ccitt_false(std::span<const std::uint8_t>(out.bytes.data(), size - kCrcBytes)));
  return out;
}

imucal::Result<CalibrationBlob> decode_calibration_blob(std::span<const std::uint8_t> bytes) {
  const auto bad = [](std::string m) { return imucal::fail(imucal::Errc::parse_error, "calibration blob: " + m); };
  if (bytes.size() < kHeaderBytes + kCrcBytes) return bad(fmt::format("{} bytes, too short for a header", bytes.size()));
  if (bytes[0] != 'G' || bytes[1] != 'C') return bad("no \"GC\" magic at its start");
  if (bytes[2] != kCalibrationBlobVersion)
    return bad(fmt::format("version {}, this program reads version {}", bytes[2], kCalibrationBlobVersion));
  const std::size_t body = bytes.size() - kCrcBytes;
  const std::uint16_t crc = static_cast<std::uint16_t>(bytes[body] | (bytes[body + 1] << 8));
  const std::uint16_t want = crc16_ccitt_false(bytes.first(body));
  if (crc != want) return bad(fmt::format("CRC 0x{:04X}, its bytes give 0x{:04X}", crc, want));
  const std::size_t n = bytes[3];
  if (n == 0 || n > kMaxSensors) return bad(fmt::format("{} sensors (1…{} expected)", n, kMaxSensors));
  Reader r(bytes.subspan(kHeaderBytes, body - kHeaderBytes));
  CalibrationBlob out;
  const auto known = imucal::known_sensors();
  for (std::size_t k = 0; k < n; ++k) {
    BlobSensor s;
    s.index = r.u8();
    const std::uint8_t unit = r.u8(), flags = r.u8();
    r.u8();
    if (!r.ok()) return bad(fmt::format("sensor record {} runs past the end", k));
    if (s.index >= known.size()) return bad(fmt::format("sensor index {} (the IMU has {})", s.index, known.size()));
    if (unit > 1) return bad(fmt::format("{}: unit code {}", known[s.index].name, unit));
    if (flags & ~kFlagGSensitivity) return bad(fmt::format("{}: unknown flags 0x{:02X}", known[s.index].name, flags));
    if (out.find(s.index)) return bad(fmt::format("{} appears twice", known[s.index].name));
    s.unit = static_cast<BlobUnit>(unit);
    s.has_g_sensitivity = flags & kFlagGSensitivity;
    for (float& v : s.M) v = get_f32(r);
    for (float& v : s.b) v = get_f32(r);
    s.time_offset_s = get_f32(r);
    if (s.has_g_sensitivity)
      for (float& v : s.G) v = get_f32(r);
    if (!r.ok()) return bad(fmt::format("sensor record {} ({}) runs past the end", k, known[s.index].name));
    out.sensors.push_back(s);
  }
  if (r.remaining() != 0) return bad(fmt::format("{} bytes after the last sensor record", r.remaining()));
  return out;
}

imucal::Calibration to_calibration(const CalibrationBlob& blob) {
  imucal::Calibration c;
  const auto known = imucal::known_sensors();
  for (const BlobSensor& s : blob.sensors) {
    if (s.index >= known.size()) continue;
    const imucal::SensorInfo& info = known[s.index];
    imucal::SensorCalibration sc;
    sc.kind = info.kind;
    sc.unit = s.unit == BlobUnit::normalised ? "normalised" : std::string(imucal::si_unit(info.kind));
    sc.model = "imu-blob";
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) sc.map.M(i, j) = s.M[static_cast<std::size_t>(3 * i + j)];
      sc.map.b[i] = s.b[static_cast<std::size_t>(i)];
    }
    sc.time_offset_s = s.time_offset_s;
    if (s.has_g_sensitivity) {
      imucal::SensorTerms t;
      Eigen::Matrix3d G;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) G(i, j) = s.G[static_cast<std::size_t>(3 * i + j)];
      t.g_sensitivity = G;
      imucal::set_sensor_terms(sc, t);
    }
    c.sensors.emplace(std::string(info.name), std::move(sc));
  }
  return c;
}

}  // namespace gimbal

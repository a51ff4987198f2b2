#include <gimbal/can_codec.hpp>

#include "enum_names.hpp"

#include <cstring>
#include <stdexcept>
#include <utility>

#include "codec/records.hpp"
#include "codec/wire.hpp"

namespace gimbal {

namespace {

using detail::BeReader;
using detail::BeWriter;
using imucal::Errc;
using imucal::fail;

static_assert(detail::kServoStateRecordBytes <= kServoStateChunks * kCanChunkDataBytes);
static_assert(detail::kImuSampleRecordBytes <= kImuSampleChunks * kCanChunkDataBytes);
static_assert(detail::kServoStateRecordBytes > (kServoStateChunks - 1) * kCanChunkDataBytes);
static_assert(detail::kImuSampleRecordBytes > (kImuSampleChunks - 1) * kCanChunkDataBytes);

constexpr std::array<std::pair<ServoParam, std::string_view>, 8> kServoParams{{
    {ServoParam::angle_kp_q16, "angle_kp_q16"},
    {ServoParam::angle_ki_q16, "angle_ki_q16"},
    {ServoParam::angle_kd_q16, "angle_kd_q16"},
    {ServoParam::angle_output_limit_permille, "angle_output_limit_permille"},
    {ServoParam::rate_kp_q16, "rate_kp_q16"},
    {ServoParam::rate_ki_q16, "rate_ki_q16"},
    {ServoParam::rate_kd_q16, "rate_kd_q16"},
    {ServoParam::rate_output_limit_permille, "rate_output_limit_permille"},
}};
constexpr std::array<std::pair<ServoCommand, std::string_view>, 2> kServoCommands{{
    {ServoCommand::hold, "hold"},
    {ServoCommand::start, "start"},
}};
constexpr std::array<std::pair<CanMessageKind, std::string_view>, 11> kCanKinds{{
    {CanMessageKind::servo_reference, "servo_reference"},
    {CanMessageKind::servo_param, "servo_param"},
    {CanMessageKind::servo_command, "servo_command"},
    {CanMessageKind::servo_state_chunk, "servo_state_chunk"},
    {CanMessageKind::imu_sample_chunk, "imu_sample_chunk"},
    {CanMessageKind::imu_calibration_data, "imu_calibration_data"},
    {CanMessageKind::imu_calibration_commit, "imu_calibration_commit"},
    {CanMessageKind::imu_calibration_ack, "imu_calibration_ack"},
    {CanMessageKind::imu_calibration_read, "imu_calibration_read"},
    {CanMessageKind::imu_calibration_info, "imu_calibration_info"},
    {CanMessageKind::imu_calibration_read_data, "imu_calibration_read_data"},
}};

using detail::name_of;
using detail::value_of;

std::uint32_t servo_index(ServoId s) {
  const auto i = static_cast<std::uint32_t>(s);
  if (i > 1) throw std::invalid_argument("CAN codec: servo must be x or y");
  return i;
}

std::uint32_t imu_base(const CanLayout& layout) {
  if (const auto why = layout.validate(); !why.empty()) throw std::invalid_argument("CanLayout: " + why);
  return layout.imu_base_id;
}

CanFrame make_frame(std::uint32_t id) {
  CanFrame f;
  f.id = id;
  return f;
}

template <class Fill>
CanFrame build(std::uint32_t id, Fill&& fill) {
  CanFrame f = make_frame(id);
  BeWriter w(f.data);
  fill(w);
  f.dlc = static_cast<std::uint8_t>(w.size());
  return f;
}

template <std::size_t N>
std::array<CanFrame, N> chunk_record(std::span<const std::uint8_t> record, std::uint32_t first_id) {
  std::array<CanFrame, N> frames{};
  for (std::size_t k = 0; k < N; ++k) {
    CanFrame& f = frames[k];
    f.id = first_id + static_cast<std::uint32_t>(k);
    f.data[0] = record[1];  // low byte of the record's leading big-endian counter
    const std::size_t begin = k * kCanChunkDataBytes;
    const std::size_t n = std::min(kCanChunkDataBytes, record.size() - begin);
    std::memcpy(f.data.data() + 1, record.data() + begin, n);
    f.dlc = static_cast<std::uint8_t>(1 + n);
  }
  return frames;
}

template <class T>
imucal::Result<T> bad_frame(const char* what) {
  return fail(Errc::invalid_data, std::string("CAN: ") + what);
}

bool usable(const CanFrame& f, std::uint8_t dlc) noexcept { return !f.remote && f.dlc == dlc; }

}  // namespace

std::string CanLayout::validate() const {
  if (imu_base_id % 0x10 != 0) return "imu_base_id must be a multiple of 0x10";
  if (imu_base_id < 0x200 || imu_base_id > 0x7F0) return "imu_base_id must be in 0x200..0x7F0";
  return {};
}

std::string_view to_string(ServoParam v) noexcept { return name_of(kServoParams, v); }
std::optional<ServoParam> parse_servo_param(std::string_view s) noexcept { return value_of(kServoParams, s); }
std::string_view to_string(ServoCommand v) noexcept { return name_of(kServoCommands, v); }
std::optional<ServoCommand> parse_servo_command(std::string_view s) noexcept {
  return value_of(kServoCommands, s);
}
std::string_view to_string(CanMessageKind v) noexcept { return name_of(kCanKinds, v); }
std::optional<CanMessageKind> parse_can_message_kind(std::string_view s) noexcept {
  return value_of(kCanKinds, s);
}

std::optional<CanAddress> classify(const CanFrame& f, const CanLayout& layout) noexcept {
  if (f.extended || f.remote) return std::nullopt;
  const std::uint32_t id = f.id;
  auto servo_kind = [&](std::uint32_t base, CanMessageKind kind) -> std::optional<CanAddress> {
    if (id == base) return CanAddress{kind, ServoId::x, 0};
    if (id == base + 1) return CanAddress{kind, ServoId::y, 0};
    return std::nullopt;
  };
  if (auto a = servo_kind(kCanServoReferenceBase, CanMessageKind::servo_reference)) return a;
  if (auto a = servo_kind(kCanServoParamBase, CanMessageKind::servo_param)) return a;
  if (auto a = servo_kind(kCanServoCommandBase, CanMessageKind::servo_command)) return a;
  for (std::uint32_t s = 0; s < 2; ++s) {
    const std::uint32_t base = kCanServoStateBase + 0x10 * s;
    if (id >= base && id < base + kServoStateChunks)
      return CanAddress{CanMessageKind::servo_state_chunk, static_cast<ServoId>(s),
                        static_cast<std::uint8_t>(id - base)};
  }
  if (!layout.validate().empty()) return std::nullopt;
  const std::uint32_t imu = layout.imu_base_id;
  if (id >= imu + kCanImuSampleOffset && id < imu + kCanImuSampleOffset + kImuSampleChunks)
    return CanAddress{CanMessageKind::imu_sample_chunk, ServoId::x,
                      static_cast<std::uint8_t>(id - imu - kCanImuSampleOffset)};
  if (id == imu + kCanImuCalDataOffset) return CanAddress{CanMessageKind::imu_calibration_data, ServoId::x, 0};
  if (id == imu + kCanImuCalCommitOffset)
    return CanAddress{CanMessageKind::imu_calibration_commit, ServoId::x, 0};
  if (id == imu + kCanImuCalAckOffset) return CanAddress{CanMessageKind::imu_calibration_ack, ServoId::x, 0};
  if (id == imu + kCanImuCalReadOffset) return CanAddress{CanMessageKind::imu_calibration_read, ServoId::x, 0};
  if (id == imu + kCanImuCalInfoOffset) return CanAddress{CanMessageKind::imu_calibration_info, ServoId::x, 0};
  if (id == imu + kCanImuCalReadDataOffset)
    return CanAddress{CanMessageKind::imu_calibration_read_data, ServoId::x, 0};
  return std::nullopt;
}

CanFrame encode_servo_reference(ServoId servo, const ServoReference& r) {
  return build(kCanServoReferenceBase + servo_index(servo), [&](BeWriter& w) { detail::write_reference(w, r); });
}

CanFrame encode_servo_param(ServoId servo, const ServoParamWrite& p) {
  return build(kCanServoParamBase + servo_index(servo), [&](BeWriter& w) {
    w.u8(static_cast<std::uint8_t>(p.param));
    w.i32(p.value);
  });
}

std::array<CanFrame, 4> encode_controller_params(const ControllerParams& p) {
  const auto first = static_cast<std::uint8_t>(p.loop == ControllerLoop::rate ? 4 : 0);
  const std::array<std::int32_t, 4> values{p.kp_q16, p.ki_q16, p.kd_q16,
                                           static_cast<std::int32_t>(p.output_limit_permille)};
  std::array<CanFrame, 4> out{};
  for (std::size_t k = 0; k < 4; ++k)
    out[k] = encode_servo_param(p.servo, {static_cast<ServoParam>(first + k), values[k]});
  return out;
}

CanFrame encode_servo_command(ServoId servo, ServoCommand c) {
  return build(kCanServoCommandBase + servo_index(servo),
               [&](BeWriter& w) { w.u8(static_cast<std::uint8_t>(c)); });
}

std::array<CanFrame, kServoStateChunks> encode_servo_state(ServoId servo, const ServoState& s) {
  std::array<std::uint8_t, detail::kServoStateRecordBytes> record{};
  BeWriter w(record);
  detail::write_servo_state(w, s);
  return chunk_record<kServoStateChunks>(record, kCanServoStateBase + 0x10 * servo_index(servo));
}

std::array<CanFrame, kImuSampleChunks> encode_imu_sample(const ImuSample& s, const CanLayout& layout) {
  std::array<std::uint8_t, detail::kImuSampleRecordBytes> record{};
  BeWriter w(record);
  detail::write_imu_sample(w, s);
  return chunk_record<kImuSampleChunks>(record, imu_base(layout) + kCanImuSampleOffset);
}

CanFrame encode_imu_calibration_data(const ImuCalibrationData& d, const CanLayout& layout) {
  if (d.length == 0 || d.length > kCanCalDataBytes)
    throw std::invalid_argument("ImuCalibrationData: length must be 1..6");
  return build(imu_base(layout) + kCanImuCalDataOffset, [&](BeWriter& w) {
    w.u16(d.offset);
    w.bytes(std::span<const std::uint8_t>(d.data.data(), d.length));
  });
}

CanFrame encode_imu_calibration_commit(const ImuCalibrationCommit& c, const CanLayout& layout) {
  return build(imu_base(layout) + kCanImuCalCommitOffset, [&](BeWriter& w) {
    w.u8(c.transfer_id);
    w.u16(c.total_bytes);
    w.u16(c.blob_crc16);
  });
}

CanFrame encode_imu_calibration_ack(const ImuCalibrationAck& a, const CanLayout& layout) {
  return build(imu_base(layout) + kCanImuCalAckOffset, [&](BeWriter& w) {
    w.u8(a.transfer_id);
    w.u8(static_cast<std::uint8_t>(a.status));
  });
}

CanFrame encode_imu_calibration_read(const ImuCalibrationReadRequest& r, const CanLayout& layout) {
  if (r.length > kMaxCalibrationChunkBytes) throw std::invalid_argument("ImuCalibrationReadRequest: length must be 0..64");
  return build(imu_base(layout) + kCanImuCalReadOffset, [&](BeWriter& w) {
    w.u16(r.offset);
    w.u8(r.length);
  });
}

CanFrame encode_imu_calibration_info(const ImuCalibrationInfo& i, const CanLayout& layout) {
  return build(imu_base(layout) + kCanImuCalInfoOffset, [&](BeWriter& w) {
    w.u16(i.stored_bytes);
    w.u16(i.capacity_bytes);
    w.u16(i.stored_crc16);
  });
}

CanFrame encode_imu_calibration_read_data(const ImuCalibrationData& d, const CanLayout& layout) {
  CanFrame f = encode_imu_calibration_data(d, layout);
  f.id = imu_base(layout) + kCanImuCalReadDataOffset;
  return f;
}

imucal::Result<ServoReference> decode_servo_reference(const CanFrame& f) {
  if (!usable(f, 5)) return bad_frame<ServoReference>("servo reference needs dlc 5");
  BeReader r(std::span<const std::uint8_t>(f.data.data(), 5));
  ServoReference ref;
  if (!detail::read_reference(r, ref)) return bad_frame<ServoReference>("unknown control mode");
  return ref;
}

imucal::Result<ServoParamWrite> decode_servo_param(const CanFrame& f) {
  if (!usable(f, 5)) return bad_frame<ServoParamWrite>("servo param needs dlc 5");
  BeReader r(std::span<const std::uint8_t>(f.data.data(), 5));
  const std::uint8_t param = r.u8();
  if (param > 7) return bad_frame<ServoParamWrite>("unknown servo parameter");
  return ServoParamWrite{static_cast<ServoParam>(param), r.i32()};
}

imucal::Result<ServoCommand> decode_servo_command(const CanFrame& f) {
  if (!usable(f, 1)) return bad_frame<ServoCommand>("servo command needs dlc 1");
  if (f.data[0] > 1) return bad_frame<ServoCommand>("unknown servo command");
  return static_cast<ServoCommand>(f.data[0]);
}

imucal::Result<ImuCalibrationData> decode_imu_calibration_data(const CanFrame& f) {
  if (f.remote || f.dlc < 3 || f.dlc > 8) return bad_frame<ImuCalibrationData>("calibration data needs dlc 3..8");
  ImuCalibrationData d;
  d.offset = static_cast<std::uint16_t>(f.data[0] << 8 | f.data[1]);
  d.length = static_cast<std::uint8_t>(f.dlc - 2);
  std::memcpy(d.data.data(), f.data.data() + 2, d.length);
  return d;
}

imucal::Result<ImuCalibrationCommit> decode_imu_calibration_commit(const CanFrame& f) {
  if (!usable(f, 5)) return bad_frame<ImuCalibrationCommit>("calibration commit needs dlc 5");
  BeReader r(std::span<const std::uint8_t>(f.data.data(), 5));
  ImuCalibrationCommit c;
  c.transfer_id = r.u8();
  c.total_bytes = r.u16();
  c.blob_crc16 = r.u16();
  return c;
}

imucal::Result<ImuCalibrationAck> decode_imu_calibration_ack(const CanFrame& f) {
  if (!usable(f, 2)) return bad_frame<ImuCalibrationAck>("calibration ack needs dlc 2");
  if (f.data[1] > 4) return bad_frame<ImuCalibrationAck>("unknown ack status");
  return ImuCalibrationAck{f.data[0], static_cast<AckStatus>(f.data[1])};
}

imucal::Result<ImuCalibrationReadRequest> decode_imu_calibration_read(const CanFrame& f) {
  if (!usable(f, 3)) return bad_frame<ImuCalibrationReadRequest>("calibration read needs dlc 3");
  BeReader r(std::span<const std::uint8_t>(f.data.data(), 3));
  ImuCalibrationReadRequest q;
  q.offset = r.u16();
  q.length = r.u8();
  if (q.length > kMaxCalibrationChunkBytes) return bad_frame<ImuCalibrationReadRequest>("read length above 64");
  return q;
}

imucal::Result<ImuCalibrationInfo> decode_imu_calibration_info(const CanFrame& f) {
  if (!usable(f, 6)) return bad_frame<ImuCalibrationInfo>("calibration info needs dlc 6");
  BeReader r(std::span<const std::uint8_t>(f.data.data(), 6));
  ImuCalibrationInfo i;
  i.stored_bytes = r.u16();
  i.capacity_bytes = r.u16();
  i.stored_crc16 = r.u16();
  return i;
}

namespace detail {

void ChunkAssembler::abandon() noexcept {
  if (next_ != 0) ++stats_.incomplete;
  next_ = 0;
}

bool ChunkAssembler::push(std::uint8_t chunk, const CanFrame& f) noexcept {
  const std::size_t last = chunks_ - 1;
  const std::size_t expected_dlc =
      chunk < last ? 8 : 1 + (record_bytes_ - last * kCanChunkDataBytes);
  if (chunk > last || f.remote || f.dlc != expected_dlc || (chunk == 0 && f.data[0] != f.data[2])) {
    ++stats_.malformed;
    abandon();
    return false;
  }
  const std::uint8_t seq_lo = f.data[0];
  if (chunk == 0) {
    abandon();
    orphan_ = false;
    seq_lo_ = seq_lo;
    t_first_ns_ = f.t_ns;
  } else if (next_ != chunk || seq_lo != seq_lo_) {
    const bool same_sample = next_ != 0 && seq_lo == seq_lo_;
    abandon();
    if (!same_sample && (!orphan_ || orphan_seq_lo_ != seq_lo)) ++stats_.incomplete;
    orphan_ = true;
    orphan_seq_lo_ = seq_lo;
    return false;
  }
  std::memcpy(buf_.data() + chunk * kCanChunkDataBytes, f.data.data() + 1, f.dlc - 1u);
  next_ = chunk + 1u;
  if (next_ < chunks_) return false;
  next_ = 0;
  ++stats_.complete;
  return true;
}

}  // namespace detail

std::optional<Assembled<ServoState>> ServoStateAssembler::push(const CanFrame& f) noexcept {
  const auto addr = classify(f);
  if (!addr || addr->kind != CanMessageKind::servo_state_chunk || addr->servo != servo_) return std::nullopt;
  if (!chunks_.push(addr->chunk, f)) return std::nullopt;
  BeReader r(chunks_.record());
  Assembled<ServoState> out;
  out.t_first_ns = chunks_.t_first_ns();
  if (!detail::read_servo_state(r, out.record)) {
    chunks_.count_malformed();
    return std::nullopt;
  }
  return out;
}

std::optional<Assembled<ImuSample>> ImuSampleAssembler::push(const CanFrame& f) noexcept {
  const auto addr = classify(f, layout_);
  if (!addr || addr->kind != CanMessageKind::imu_sample_chunk) return std::nullopt;
  if (!chunks_.push(addr->chunk, f)) return std::nullopt;
  BeReader r(chunks_.record());
  Assembled<ImuSample> out;
  out.t_first_ns = chunks_.t_first_ns();
  detail::read_imu_sample(r, out.record);
  return out;
}

}  // namespace gimbal

// Calibration upload into the virtual IMU through the real Session and gateway
// emulator, on one fake time: the round trip with its read-back, and each way an
// upload can fail, with what the IMU holds afterwards.
#include <gtest/gtest.h>

#include <fmt/format.h>
#include <functional>

#include <cmath>
#include <gimbal/frame_codec.hpp>
#include <gimbal/imu_calibration_blob.hpp>
#include <gimbal/imu_upload.hpp>
#include <imucal/corrector.hpp>
#include <imucal/sensor_terms.hpp>
#include <tuple>

#include "cosim_rig.hpp"

namespace gimbal {
namespace {

using testing::CoSimRig;

// The host's end of the link, with a hook that may change or swallow each frame
// the PC writes (the Session writes one frame per call).
class FrameTamperingStream final : public ByteStream {
 public:
  // Returns false to drop the frame; may edit the payload (the CRC is redone).
  using Hook = std::function<bool(std::uint8_t type, std::uint8_t& seq, std::vector<std::uint8_t>& payload)>;
  FrameTamperingStream(std::unique_ptr<ByteStream> inner, Hook hook) : inner_(std::move(inner)), hook_(std::move(hook)) {}
  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override {
    return inner_->read(buf, deadline_ns);
  }
  Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) override {
    if (data.size() < kFrameOverheadBytes) return inner_->write(data, deadline_ns);
    const std::uint8_t type = data[3];
    std::uint8_t seq = data[4];
    std::vector<std::uint8_t> payload(data.begin() + kFrameHeaderBytes, data.end() - 2);
    if (lost) return imucal::fail(Errc::link_lost, "cable pulled");
    if (!hook_(type, seq, payload)) return {};
    if (lost) return imucal::fail(Errc::link_lost, "cable pulled");
    std::array<std::uint8_t, kMaxFrameBytes> out{};
    const std::size_t n = encode_frame(type, seq, payload, out);
    return inner_->write(std::span<const std::uint8_t>(out.data(), n), deadline_ns);
  }
  void close() noexcept override { inner_->close(); }
  ByteStreamStats stats() const override { return inner_->stats(); }
  Clock& clock() const override { return inner_->clock(); }
  bool lost = false;

 private:
  std::unique_ptr<ByteStream> inner_;
  Hook hook_;
};

constexpr auto kChunk = static_cast<std::uint8_t>(MessageType::imu_calibration_chunk);
constexpr auto kCommit = static_cast<std::uint8_t>(MessageType::imu_calibration_commit);

struct UploadRig {
  explicit UploadRig(FrameTamperingStream::Hook h = nullptr, VirtualGimbalOptions vo = {})
      : rig(vo), hook(std::move(h)) {
    auto tamper = std::make_unique<FrameTamperingStream>(
        std::move(rig.host),
        [this](std::uint8_t t, std::uint8_t& q, std::vector<std::uint8_t>& p) { return hook ? hook(t, q, p) : true; });
    stream = tamper.get();
    SessionOptions so;
    so.request_timeout_ms = 100;
    so.retries = 2;
    auto s = Session::connect(std::move(tamper), so);
    EXPECT_TRUE(s) << s.error().what();
    session = std::move(*s);
  }
  CoSimRig rig;
  FrameTamperingStream::Hook hook;
  FrameTamperingStream* stream = nullptr;
  std::unique_ptr<Session> session;
};

std::vector<std::uint8_t> test_blob(std::size_t n, std::uint8_t salt) {
  std::vector<std::uint8_t> b(n);
  for (std::size_t i = 0; i < n; ++i) b[i] = static_cast<std::uint8_t>(i * 31 + salt);
  return b;
}

TEST(ImuUpload, RoundTripIsStoredAndReadBack) {
  UploadRig u;
  auto empty = read_imu_calibration(*u.session);
  ASSERT_TRUE(empty) << empty.error().what();
  EXPECT_TRUE(empty->blob.empty());
  EXPECT_EQ(empty->capacity_bytes, 1024u);

  const auto blob = test_blob(286, 5);  // five sensors' records: 5 chunks, the last one short
  auto r = upload_imu_calibration(*u.session, blob);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(r->chunks, 5u);
  EXPECT_EQ(r->transfers, 1);
  EXPECT_FALSE(r->commit_ack_lost);
  EXPECT_TRUE(r->previous.empty());
  EXPECT_EQ(u.rig.gimbal->imu_calibration_blob(), blob);
  auto back = read_imu_calibration(*u.session);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->blob, blob);
  EXPECT_EQ(back->crc16, crc16_ccitt_false(blob));

  // A second upload reports the first as what it replaced.
  const auto second = test_blob(100, 9);
  r = upload_imu_calibration(*u.session, second);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(r->previous, blob);
  EXPECT_EQ(u.rig.gimbal->imu_calibration_blob(), second);
}

TEST(ImuUpload, ALostChunkIsSentAgainAndPersistentDamageKeepsThePrevious) {
  int damaged = 0, to_damage = 1;
  UploadRig u([&](std::uint8_t type, std::uint8_t&, std::vector<std::uint8_t>& p) {
    if (type == kChunk && p[3] == 64 && p[4] == 0 && damaged < to_damage) {  // the chunk at offset 64
      p.back() ^= 0x10;  // a valid frame with a wrong byte: only the blob's CRC can tell
      ++damaged;
    }
    return true;
  });
  const auto first = test_blob(200, 1);
  auto r = upload_imu_calibration(*u.session, first);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(r->transfers, 2);  // the IMU refused the first commit
  EXPECT_EQ(u.rig.gimbal->imu_calibration_blob(), first);

  damaged = 0, to_damage = 100;
  const auto second = test_blob(200, 2);
  r = upload_imu_calibration(*u.session, second);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::device_nack);
  EXPECT_EQ(r.error().message,
            fmt::format("the IMU refused the calibration 3 times (its size or CRC did not match: chunks lost on the "
                        "link); the IMU keeps its previous calibration (200 bytes, CRC 0x{:04X})",
                        crc16_ccitt_false(first)));
  EXPECT_EQ(u.rig.gimbal->imu_calibration_blob(), first);
}

TEST(ImuUpload, TooLargeForTheStorageIsRefusedBeforeSending) {
  VirtualGimbalOptions vo;
  vo.imu_calibration_capacity_bytes = 256;
  int chunks = 0;
  UploadRig u(
      [&](std::uint8_t type, std::uint8_t&, std::vector<std::uint8_t>&) {
        chunks += type == kChunk;
        return true;
      },
      vo);
  auto r = upload_imu_calibration(*u.session, test_blob(300, 3));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::invalid_data);
  EXPECT_EQ(r.error().message,
            "the calibration is 300 bytes, the IMU stores at most 256: nothing was sent; the IMU still holds no "
            "calibration");
  EXPECT_EQ(chunks, 0);
  EXPECT_TRUE(u.rig.gimbal->imu_calibration_blob().empty());
}

TEST(ImuUpload, NoAckForTheCommitIsResolvedByTheReadBack) {
  bool drop_commits = true;
  UploadRig u([&](std::uint8_t type, std::uint8_t&, std::vector<std::uint8_t>&) { return !(drop_commits && type == kCommit); });
  auto r = upload_imu_calibration(*u.session, test_blob(120, 4));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::timeout);
  EXPECT_EQ(r.error().message, "no ack for the commit in 3 transfers; the read-back shows that the IMU still holds no calibration");
  EXPECT_TRUE(u.rig.gimbal->imu_calibration_blob().empty());

  // Only the acks lost: every commit arrives, but with another sequence number than
  // the session waits for, so no ack matches. The first stores the blob (the later
  // ones find the receive buffer cleared); the read-back shows it stored.
  const auto blob = test_blob(120, 6);
  u.hook = [&](std::uint8_t type, std::uint8_t& seq, std::vector<std::uint8_t>&) {
    if (type == kCommit) seq = static_cast<std::uint8_t>(seq + 100);
    return true;
  };
  r = upload_imu_calibration(*u.session, blob);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_TRUE(r->commit_ack_lost);
  EXPECT_EQ(r->transfers, 1);
  EXPECT_EQ(u.rig.gimbal->imu_calibration_blob(), blob);
}

TEST(ImuUpload, LinkLostMidUploadKeepsThePrevious) {
  int chunks = 0;
  UploadRig* self = nullptr;
  UploadRig u([&](std::uint8_t type, std::uint8_t&, std::vector<std::uint8_t>&) {
    if (type == kChunk && ++chunks == 3) self->stream->lost = true;
    return true;
  });
  self = &u;
  auto r = upload_imu_calibration(*u.session, test_blob(300, 7));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::link_lost);
  EXPECT_EQ(r.error().message,
            "upload stopped after 2 of 5 chunks: cable pulled; no commit was sent, so the IMU still holds no "
            "calibration");
  EXPECT_TRUE(u.rig.gimbal->imu_calibration_blob().empty());
}

TEST(ImuCalibrationBlobInSim, StoredBlobDecodesToTheUploadedCalibration) {
  imucal::Calibration c;
  imucal::SensorCalibration g;
  g.kind = imucal::SensorKind::gyro;
  g.unit = "rad/s";
  g.map.M = Eigen::Matrix3d::Identity() * 1.527e-4;
  g.map.b = Eigen::Vector3d(0.01, -0.02, 0.003);
  c.sensors.emplace("gyr1", g);
  auto e = encode_calibration_blob(c);
  ASSERT_TRUE(e);
  UploadRig u;
  ASSERT_TRUE(upload_imu_calibration(*u.session, e->bytes));
  auto stored = read_imu_calibration(*u.session);
  ASSERT_TRUE(stored);
  auto d = decode_calibration_blob(stored->blob);
  ASSERT_TRUE(d) << d.error().what();
  EXPECT_EQ(*d, e->blob);
}

// ---- The IMU's calibrated output (imu_calibrated) after an upload ----

constexpr double kF32Unit = 0x1p-24;  // float32 unit roundoff (round to nearest)

// The virtual gimbal's own sensors as a calibration: what a perfect fit would give.
imucal::Calibration truth_calibration(const CoSimRig& rig) { return rig.gimbal->truth(); }

// Drives both axes and collects `seconds` of telemetry, from 20 ms on: samples
// still pending in the assembler (6 ms horizon) at a switch or a commit are dropped.
std::vector<TelemetrySample> record(Session& s, double seconds) {
  const std::int64_t now = s.clock().now_ns();
  EXPECT_TRUE(s.send(Reference{1, {ControlMode::rate, 120'000}, {ControlMode::rate, -75'000}}, now + 1'000'000'000));
  std::vector<TelemetrySample> out;
  EXPECT_TRUE(s.pump(now + 20'000'000));
  s.take_samples(out);
  out.clear();
  EXPECT_TRUE(s.pump(s.clock().now_ns() + static_cast<std::int64_t>(seconds * 1e9)));
  s.take_samples(out);
  return out;
}

const Vec3Lsb& raw_of(const ImuSampleSi& m, std::uint8_t index) {
  return index == kImuSensorAcc1   ? m.acc1_lsb
         : index == kImuSensorAcc2 ? m.acc2_lsb
         : index == kImuSensorGyr1 ? m.gyr1_lsb
                                   : m.gyr2_lsb;
}

std::array<float, 3> f32(const Vec3Lsb& v) { return {float(v[0]), float(v[1]), float(v[2])}; }

// Every fresh sample's streamed values are `blob`'s, computed by the blob's own apply.
int expect_streamed_from(const std::vector<TelemetrySample>& samples, const CalibrationBlob& blob) {
  const BlobSensor* g = blob.find(kImuSensorGyr1);
  const BlobSensor* a = blob.find(kImuSensorAcc1);
  int n = 0;
  for (const auto& s : samples) {
    if (!s.imu.valid || !s.imu.fresh) continue;
    EXPECT_EQ(s.imu.cal_gyro_sensor, kImuSensorGyr1);
    if (s.imu.cal_gyro_sensor != kImuSensorGyr1) return n;
    EXPECT_EQ(s.imu.gyro_cal_rad_s, CalibrationBlob::apply(*g, f32(s.imu.gyr1_lsb))) << s.imu.data_index;
    EXPECT_EQ(s.imu.accel_cal_m_s2, CalibrationBlob::apply(*a, f32(s.imu.acc1_lsb))) << s.imu.data_index;
    ++n;
  }
  return n;
}

TEST(ImuCalibratedOutput, TheAssemblerJoinsValuesToTheSampleOfTheirDataIndex) {
  TelemetryAssembler a;
  ServoState x;
  x.sample_seq = 1;
  ImuData imu;
  imu.t_gateway_us = 1'000'100;
  imu.sample.data_index = 5;
  a.feed(ServoTelemetry{ServoId::x, 1'000'000, x});
  a.feed(ServoTelemetry{ServoId::y, 1'000'050, x});
  a.feed(imu);
  a.feed(ImuCalibrated{5, kImuSensorGyr1, kImuSensorAcc2, {1, 2, 3}, {4, 5, 6}});
  a.feed(ImuCalibrated{9, kImuSensorGyr1, kImuSensorAcc2, {7, 7, 7}, {7, 7, 7}});  // no sample 9
  a.finish();
  std::vector<TelemetrySample> out;
  ASSERT_EQ(a.take(out), 1u);
  EXPECT_EQ(out[0].imu.data_index, 5);
  EXPECT_EQ(out[0].imu.cal_gyro_sensor, kImuSensorGyr1);
  EXPECT_EQ(out[0].imu.cal_accel_sensor, kImuSensorAcc2);
  EXPECT_EQ(out[0].imu.gyro_cal_rad_s, (std::array<float, 3>{1, 2, 3}));
  EXPECT_EQ(out[0].imu.accel_cal_m_s2, (std::array<float, 3>{4, 5, 6}));
  EXPECT_EQ(a.stats().imu_calibrated, 1u);
  EXPECT_EQ(a.stats().imu_calibrated_unmatched, 1u);
}

TEST(ImuCalibratedOutput, AgreesWithTheCorrectorInDoubleToFloat32Precision) {
  UploadRig u;
  const imucal::Calibration cal = truth_calibration(u.rig);
  auto e = encode_calibration_blob(cal);
  ASSERT_TRUE(e) << e.error().what();
  ASSERT_FALSE(e->blob.find(kImuSensorGyr1)->has_g_sensitivity);  // M·raw + b is the whole model here

  auto st = u.session->set_imu_output({true, kImuSensorGyr1, kImuSensorAcc1});
  ASSERT_TRUE(st) << st.error().what();
  EXPECT_EQ(st->state, ImuOutputState::no_calibration);
  ASSERT_TRUE(upload_imu_calibration(*u.session, e->bytes));
  st = u.session->set_imu_output({true, kImuSensorGyr1, kImuSensorAcc1});
  ASSERT_TRUE(st) << st.error().what();
  EXPECT_EQ(st->state, ImuOutputState::streaming);
  EXPECT_EQ(st->gyro_sensor, kImuSensorGyr1);
  EXPECT_EQ(st->accel_sensor, kImuSensorAcc1);
  EXPECT_EQ(st->blob_crc16, crc16_ccitt_false(e->bytes));

  const auto samples = record(*u.session, 1.0);
  const imucal::ImuCorrector corrector(cal);
  // Float32 evaluation of b + Σ M_ij·r_j against the exact one: M and b rounded to
  // float32 (u|M_ij r_j|, u|b_i|), each product rounded (u|M_ij r_j|), three sums
  // each within u of their partial sum: |diff| ≤ 5u·(Σ_j |M_ij||r_j| + |b_i|).
  std::size_t compared = 0;
  double max_gyro = 0, worst_ratio = 0;
  for (const auto& s : samples) {
    if (!s.imu.valid || !s.imu.fresh) continue;
    ASSERT_EQ(s.imu.cal_gyro_sensor, kImuSensorGyr1);
    ASSERT_EQ(s.imu.cal_accel_sensor, kImuSensorAcc1);
    for (auto [index, name, streamed] : {std::tuple{kImuSensorGyr1, "gyr1", s.imu.gyro_cal_rad_s},
                                         std::tuple{kImuSensorAcc1, "acc1", s.imu.accel_cal_m_s2}}) {
      const Vec3Lsb& r = raw_of(s.imu, index);
      const Eigen::Vector3d raw(r[0], r[1], r[2]);
      const Eigen::Vector3d want = corrector.apply(*imucal::ImuCorrector::slot(name), raw);
      const imucal::AffineModel& map = cal.sensors.at(name).map;
      for (int i = 0; i < 3; ++i) {
        const double bound = 5 * kF32Unit * ((map.M.row(i).cwiseAbs() * raw.cwiseAbs())(0) + std::abs(map.b[i]));
        const double diff = std::abs(double(streamed[static_cast<std::size_t>(i)]) - want[i]);
        EXPECT_LE(diff, bound) << name << " axis " << i << " sample " << s.imu.data_index;
        worst_ratio = std::max(worst_ratio, diff / bound);
      }
      if (index == kImuSensorGyr1) max_gyro = std::max(max_gyro, want.norm());
    }
    ++compared;
  }
  EXPECT_GE(compared, 240u);    // 1 s at 250 Hz
  EXPECT_GT(max_gyro, 1.0);     // the axes turned: the values are far from the offsets alone
  EXPECT_GT(worst_ratio, 0.0);  // float32 really rounded (the comparison can fail)
  EXPECT_EQ(u.session->health().assembler.imu_calibrated_unmatched, 0u);
}

TEST(ImuCalibratedOutput, EveryFailedUploadLeavesThePreviousCalibrationStreaming) {
  VirtualGimbalOptions vo;
  vo.imu_calibration_capacity_bytes = 300;  // A (286 bytes) fits, A with a g-sensitivity does not
  enum class Fault { none, damaged_chunk, no_commit } fault = Fault::none;
  UploadRig u(
      [&](std::uint8_t type, std::uint8_t&, std::vector<std::uint8_t>& p) {
        if (fault == Fault::damaged_chunk && type == kChunk && p[3] == 64 && p[4] == 0) p.back() ^= 0x10;
        return !(fault == Fault::no_commit && type == kCommit);
      },
      vo);
  const imucal::Calibration a = truth_calibration(u.rig);
  auto ea = encode_calibration_blob(a);
  ASSERT_TRUE(ea);
  ASSERT_TRUE(upload_imu_calibration(*u.session, ea->bytes));
  ASSERT_EQ(u.session->set_imu_output({true, kImuSensorGyr1, kImuSensorAcc1})->state, ImuOutputState::streaming);
  EXPECT_GE(expect_streamed_from(record(*u.session, 0.2), ea->blob), 40);

  imucal::Calibration b = a;  // another gyro scale: its values differ from A's
  b.sensors.at("gyr1").map.M *= 1.01;
  auto eb = encode_calibration_blob(b);
  imucal::Calibration big = a;
  imucal::SensorTerms t;
  t.g_sensitivity = Eigen::Matrix3d::Identity() * 1e-4;
  imucal::set_sensor_terms(big.sensors.at("gyr1"), t);
  auto ebig = encode_calibration_blob(big);
  ASSERT_TRUE(eb && ebig);
  ASSERT_GT(ebig->bytes.size(), 300u);

  for (auto [f, blob, what] : {std::tuple{Fault::damaged_chunk, &eb->bytes, "a chunk damaged on every transfer"},
                               std::tuple{Fault::no_commit, &eb->bytes, "no commit arrives"},
                               std::tuple{Fault::none, &ebig->bytes, "too large for the storage"}}) {
    SCOPED_TRACE(what);
    fault = f;
    EXPECT_FALSE(upload_imu_calibration(*u.session, *blob));
    fault = Fault::none;
    EXPECT_EQ(u.session->health().imu_output->blob_crc16, crc16_ccitt_false(ea->bytes));
    EXPECT_GE(expect_streamed_from(record(*u.session, 0.2), ea->blob), 40);
  }
  // The link lost mid-upload is LinkLostMidUploadKeepsThePrevious: no commit, the stored blob unchanged.

  // And a successful upload switches the stream to the new calibration at once.
  ASSERT_TRUE(upload_imu_calibration(*u.session, eb->bytes));
  EXPECT_EQ(u.session->health().imu_output->blob_crc16, crc16_ccitt_false(eb->bytes));
  EXPECT_GE(expect_streamed_from(record(*u.session, 0.2), eb->blob), 40);
}

TEST(ImuCalibratedOutput, AGSensitivityTakesTheStreamedAccelerometer) {
  UploadRig u;
  imucal::Calibration c = truth_calibration(u.rig);
  imucal::SensorTerms t;
  t.g_sensitivity = (Eigen::Matrix3d() << 2e-3, -1e-3, 5e-4, 0, 1e-3, 0, -2e-3, 0, 3e-3).finished();
  imucal::set_sensor_terms(c.sensors.at("gyr1"), t);
  auto e = encode_calibration_blob(c);
  ASSERT_TRUE(e) << e.error().what();
  const BlobSensor& g = *e->blob.find(kImuSensorGyr1);
  const BlobSensor& a = *e->blob.find(kImuSensorAcc1);
  ASSERT_TRUE(g.has_g_sensitivity);
  ASSERT_TRUE(upload_imu_calibration(*u.session, e->bytes));
  ASSERT_EQ(u.session->set_imu_output({true, kImuSensorGyr1, kImuSensorAcc1})->state, ImuOutputState::streaming);
  int n = 0;
  for (const auto& s : record(*u.session, 0.2)) {
    if (!s.imu.fresh) continue;
    const auto f = CalibrationBlob::apply(a, f32(s.imu.acc1_lsb));
    EXPECT_EQ(s.imu.gyro_cal_rad_s, CalibrationBlob::apply(g, f32(s.imu.gyr1_lsb), f));
    // G·f is there: about 2e-2 rad/s with gravity along some axis, far above float32 rounding.
    EXPECT_NE(s.imu.gyro_cal_rad_s, CalibrationBlob::apply(g, f32(s.imu.gyr1_lsb)));
    ++n;
  }
  EXPECT_GE(n, 40);
  // The same gyro without its accelerometer in the blob cannot be calibrated.
  c.sensors.erase("acc1");
  e = encode_calibration_blob(c);
  ASSERT_TRUE(e && upload_imu_calibration(*u.session, e->bytes));
  EXPECT_EQ(u.session->health().imu_output->gyro_sensor, kNoSensor);
  EXPECT_EQ(u.session->health().imu_output->accel_sensor, kNoSensor);
}

TEST(ImuCalibratedOutput, NoValuesWithoutAValidBlobOrInReducedTelemetry) {
  UploadRig u;
  ASSERT_TRUE(upload_imu_calibration(*u.session, test_blob(200, 3)));  // stored, but no "GC" blob
  auto st = u.session->set_imu_output({true, kImuSensorGyr2, kImuSensorAcc2});
  ASSERT_TRUE(st);
  EXPECT_EQ(st->state, ImuOutputState::invalid_calibration);
  EXPECT_EQ(st->gyro_sensor, kNoSensor);
  EXPECT_EQ(st->blob_crc16, crc16_ccitt_false(test_blob(200, 3)));
  for (const auto& s : record(*u.session, 0.2)) EXPECT_EQ(s.imu.cal_gyro_sensor, kNoSensor);
  EXPECT_EQ(u.session->health().assembler.imu_calibrated, 0u);

  // A valid blob with gyr1 only: gyr2 and acc2 asked for come as "not in the blob".
  imucal::Calibration c;
  c.sensors.emplace("gyr1", truth_calibration(u.rig).sensors.at("gyr1"));
  auto e = encode_calibration_blob(c);
  ASSERT_TRUE(e && upload_imu_calibration(*u.session, e->bytes));
  EXPECT_EQ(u.session->health().imu_output->state, ImuOutputState::streaming);
  EXPECT_EQ(u.session->health().imu_output->gyro_sensor, kNoSensor);
  const auto none = record(*u.session, 0.1);
  ASSERT_FALSE(none.empty());
  EXPECT_TRUE(std::isnan(none.back().imu.gyro_cal_rad_s[0]));

  ASSERT_TRUE(u.session->request(LinkConfig{1'000'000, TelemetryMode::reduced}));
  (void)record(*u.session, 0.1);
  EXPECT_EQ(u.session->health().imu_output->state, ImuOutputState::not_full_telemetry);
  st = u.session->set_imu_output({true, kImuSensorGyr1, kImuSensorAcc1});
  ASSERT_TRUE(st);
  EXPECT_EQ(st->state, ImuOutputState::not_full_telemetry);
  const auto before =
      u.session->health().assembler.imu_calibrated + u.session->health().assembler.imu_calibrated_unmatched;
  (void)record(*u.session, 0.2);
  EXPECT_EQ(u.session->health().assembler.imu_calibrated + u.session->health().assembler.imu_calibrated_unmatched,
            before);
}

}  // namespace
}  // namespace gimbal

// Calibration upload into the virtual IMU through the real Session and gateway
// emulator, on one fake time: the round trip with its read-back, and each way an
// upload can fail, with what the IMU holds afterwards.
#include <gtest/gtest.h>

#include <fmt/format.h>
#include <functional>

#include <gimbal/frame_codec.hpp>
#include <gimbal/imu_calibration_blob.hpp>
#include <gimbal/imu_upload.hpp>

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

}  // namespace
}  // namespace gimbal

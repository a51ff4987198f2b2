#include <gimbal/can_codec.hpp>

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "gimbal/codec_samples.hpp"

namespace gimbal {
namespace {

std::string text(const CanFrame& f) { return to_string(f); }

// Golden vectors (also in docs/protocol.md): big-endian, offset-binary.
TEST(CanCodec, ServoReferenceEncodesToGoldenFrame) {
  EXPECT_EQ(text(encode_servo_reference(ServoId::y, {ControlMode::rate, -100'000})), "011#027FFE7960");
  EXPECT_EQ(text(encode_servo_reference(ServoId::x, {ControlMode::none, 0})), "010#0080000000");
}

TEST(CanCodec, ServoStateEncodesToGoldenChunks) {
  const auto frames = encode_servo_state(ServoId::x, test::sample_servo_state());
  EXPECT_EQ(text(frames[0]), "100#0102010800800138");
  EXPECT_EQ(text(frames[1]), "101#01807F06807D0180");
  EXPECT_EQ(text(frames[2]), "102#0102BF20");
  EXPECT_EQ(encode_servo_state(ServoId::y, test::sample_servo_state())[0].id, 0x110u);
}

TEST(CanCodec, ServoParamAndCommandRoundTrip) {
  const ServoParamWrite p{ServoParam::rate_kd_q16, -65536};
  const CanFrame f = encode_servo_param(ServoId::y, p);
  EXPECT_EQ(text(f), "021#067FFF0000");
  EXPECT_EQ(decode_servo_param(f).value(), p);
  const CanFrame c = encode_servo_command(ServoId::x, ServoCommand::start);
  EXPECT_EQ(text(c), "030#01");
  EXPECT_EQ(decode_servo_command(c).value(), ServoCommand::start);
}

TEST(CanCodec, ControllerParamsBecomeFourRegisterWritesOfTheirLoop) {
  const ControllerParams p{ServoId::x, ControllerLoop::rate, 1, 2, 3, 800};
  const auto frames = encode_controller_params(p);
  const std::array<ServoParam, 4> regs{ServoParam::rate_kp_q16, ServoParam::rate_ki_q16, ServoParam::rate_kd_q16,
                                       ServoParam::rate_output_limit_permille};
  const std::array<std::int32_t, 4> values{1, 2, 3, 800};
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(frames[k].id, kCanServoParamBase);
    const auto w = decode_servo_param(frames[k]);
    ASSERT_TRUE(w.has_value());
    EXPECT_EQ(w->param, regs[k]);
    EXPECT_EQ(w->value, values[k]);
  }
}

TEST(CanCodec, DecodersRejectWrongDlcRemoteFramesAndUnknownEnums) {
  CanFrame f = encode_servo_reference(ServoId::x, {ControlMode::angle, 5});
  f.dlc = 4;
  EXPECT_FALSE(decode_servo_reference(f).has_value());
  f = encode_servo_reference(ServoId::x, {ControlMode::angle, 5});
  f.remote = true;
  EXPECT_FALSE(decode_servo_reference(f).has_value());
  f = encode_servo_reference(ServoId::x, {ControlMode::angle, 5});
  f.data[0] = 9;
  EXPECT_FALSE(decode_servo_reference(f).has_value());
  CanFrame c = encode_servo_command(ServoId::x, ServoCommand::hold);
  c.data[0] = 2;
  EXPECT_FALSE(decode_servo_command(c).has_value());
  CanFrame a = encode_imu_calibration_ack({1, AckStatus::ok});
  a.data[1] = 5;
  EXPECT_FALSE(decode_imu_calibration_ack(a).has_value());
}

TEST(CanCodec, ClassifyMapsEveryIdOfTheLayout) {
  const CanLayout layout{0x240};
  auto at = [&](std::uint32_t id) {
    CanFrame f;
    f.id = id;
    return classify(f, layout);
  };
  EXPECT_EQ(at(0x010), (CanAddress{CanMessageKind::servo_reference, ServoId::x, 0}));
  EXPECT_EQ(at(0x031), (CanAddress{CanMessageKind::servo_command, ServoId::y, 0}));
  EXPECT_EQ(at(0x112), (CanAddress{CanMessageKind::servo_state_chunk, ServoId::y, 2}));
  EXPECT_FALSE(at(0x103).has_value());
  EXPECT_EQ(at(0x247), (CanAddress{CanMessageKind::imu_sample_chunk, ServoId::x, 7}));
  EXPECT_EQ(at(0x248)->kind, CanMessageKind::imu_calibration_data);
  EXPECT_EQ(at(0x249)->kind, CanMessageKind::imu_calibration_commit);
  EXPECT_EQ(at(0x24A)->kind, CanMessageKind::imu_calibration_ack);
  EXPECT_FALSE(at(0x200).has_value());  // the default IMU base is not this layout's
  CanFrame ext;
  ext.id = 0x010;
  ext.extended = true;
  EXPECT_FALSE(classify(ext).has_value());
}

TEST(CanCodec, LayoutValidationRefusesUnalignedOrCollidingBases) {
  EXPECT_EQ(CanLayout{}.validate(), "");
  EXPECT_NE(CanLayout{0x205}.validate(), "");
  EXPECT_NE(CanLayout{0x100}.validate(), "");
  EXPECT_THROW(encode_imu_sample(ImuSample{}, CanLayout{0x205}), std::invalid_argument);
}

TEST(CanCodec, ServoStateRoundTripsThroughTheAssemblerWithFirstChunkTime) {
  ServoStateAssembler asm_x(ServoId::x);
  auto frames = encode_servo_state(ServoId::x, test::sample_servo_state());
  frames[0].t_ns = 1000;
  frames[1].t_ns = 1200;
  frames[2].t_ns = 1400;
  EXPECT_FALSE(asm_x.push(frames[0]).has_value());
  EXPECT_FALSE(asm_x.push(frames[1]).has_value());
  const auto out = asm_x.push(frames[2]);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(out->record, test::sample_servo_state());
  EXPECT_EQ(out->t_first_ns, 1000);
  EXPECT_EQ(asm_x.stats().complete, 1u);
  // Servo Y's frames are not servo X's business.
  for (const auto& f : encode_servo_state(ServoId::y, test::sample_servo_state()))
    EXPECT_FALSE(asm_x.push(f).has_value());
  EXPECT_EQ(asm_x.stats().complete, 1u);
}

TEST(CanCodec, ImuSampleRoundTripsThroughTheAssembler) {
  const CanLayout layout{0x230};
  const auto frames = encode_imu_sample(test::sample_imu_sample(), layout);
  EXPECT_EQ(frames[0].id, 0x230u);
  EXPECT_EQ(frames[7].id, 0x237u);
  EXPECT_EQ(frames[7].dlc, 4);  // 52 = 7·7 + 3 record bytes
  ImuSampleAssembler a(layout);
  std::optional<Assembled<ImuSample>> out;
  for (const auto& f : frames) out = a.push(f);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(out->record, test::sample_imu_sample());
}

TEST(CanCodec, AssemblerDropsMixedAndIncompleteSamplesAndRecovers) {
  ImuSample s1 = test::sample_imu_sample();
  ImuSample s2 = s1;
  s2.data_index = static_cast<std::uint16_t>(s1.data_index + 1);
  s2.gyr1_lsb = {9, 9, 9};
  const auto f1 = encode_imu_sample(s1);
  const auto f2 = encode_imu_sample(s2);
  ImuSampleAssembler a;
  // s1 loses chunk 3; s2 is complete.
  for (std::size_t k = 0; k < kImuSampleChunks; ++k)
    if (k != 3) {
      EXPECT_FALSE(a.push(f1[k]).has_value());
    }
  std::optional<Assembled<ImuSample>> out;
  for (const auto& f : f2) out = a.push(f);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(out->record, s2);
  EXPECT_EQ(a.stats().incomplete, 1u);
  EXPECT_EQ(a.stats().complete, 1u);

  // Chunks of s1 arriving after s2 started are mixed: neither sample is produced.
  ImuSampleAssembler b;
  for (std::size_t k = 0; k < 4; ++k) b.push(f2[k]);
  for (std::size_t k = 4; k < kImuSampleChunks; ++k) EXPECT_FALSE(b.push(f1[k]).has_value());
  EXPECT_EQ(b.stats().complete, 0u);
  EXPECT_EQ(b.stats().incomplete, 2u);  // s2 abandoned, s1's orphan chunks counted once

  // A chunk with the wrong dlc is malformed.
  CanFrame bad = f1[0];
  bad.dlc = 7;
  ImuSampleAssembler c;
  c.push(bad);
  EXPECT_EQ(c.stats().malformed, 1u);
}

TEST(CanCodec, CalibrationFramesRoundTrip) {
  ImuCalibrationData d;
  d.offset = 0x0102;
  d.length = 6;
  d.data = {1, 2, 3, 4, 5, 6};
  const CanFrame f = encode_imu_calibration_data(d);
  EXPECT_EQ(text(f), "208#0102010203040506");
  EXPECT_EQ(decode_imu_calibration_data(f).value(), d);
  d.length = 0;
  EXPECT_THROW(encode_imu_calibration_data(d), std::invalid_argument);

  const ImuCalibrationCommit c{3, 245, 0xBEEF};
  const CanFrame cf = encode_imu_calibration_commit(c);
  EXPECT_EQ(text(cf), "209#0300F5BEEF");
  EXPECT_EQ(decode_imu_calibration_commit(cf).value(), c);
  const ImuCalibrationAck ack{3, AckStatus::busy};
  EXPECT_EQ(decode_imu_calibration_ack(encode_imu_calibration_ack(ack)).value(), ack);
}

TEST(CanCodecProperty, RandomServoAndImuRecordsRoundTrip) {
  std::mt19937 rng(11);
  for (int i = 0; i < 500; ++i) {
    const auto m = test::random_message(rng);
    if (const auto* t = std::get_if<ServoTelemetry>(&m)) {
      ServoStateAssembler a(t->servo);
      std::optional<Assembled<ServoState>> out;
      for (const auto& f : encode_servo_state(t->servo, t->state)) out = a.push(f);
      ASSERT_TRUE(out.has_value());
      EXPECT_EQ(out->record, t->state);
    } else if (const auto* d = std::get_if<ImuData>(&m)) {
      ImuSampleAssembler a;
      std::optional<Assembled<ImuSample>> out;
      for (const auto& f : encode_imu_sample(d->sample)) out = a.push(f);
      ASSERT_TRUE(out.has_value());
      EXPECT_EQ(out->record, d->sample);
    }
  }
}

TEST(CanCodecProperty, DecodersAndAssemblersSurviveArbitraryFrames) {
  std::mt19937 rng(5);
  ServoStateAssembler sx(ServoId::x);
  ImuSampleAssembler imu;
  for (int i = 0; i < 20000; ++i) {
    CanFrame f;
    f.id = i % 2 ? 0x100 + rng() % 0x120 : rng() % 0x800;
    f.dlc = static_cast<std::uint8_t>(rng() % 9);
    f.remote = rng() % 20 == 0;
    for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
    (void)decode_servo_reference(f);
    (void)decode_servo_param(f);
    (void)decode_servo_command(f);
    (void)decode_imu_calibration_data(f);
    (void)decode_imu_calibration_commit(f);
    (void)decode_imu_calibration_ack(f);
    (void)sx.push(f);
    (void)imu.push(f);
  }
  EXPECT_GT(sx.stats().malformed + sx.stats().incomplete, 0u);
}

}  // namespace
}  // namespace gimbal

#include <gimbal/frame_codec.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "gimbal/codec_samples.hpp"

namespace gimbal {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes hex(std::string_view s) {
  Bytes out;
  int nibble = -1;
  for (char c : s) {
    int v = -1;
    if (c >= '0' && c <= '9') v = c - '0';
    if (c >= 'A' && c <= 'F') v = c - 'A' + 10;
    if (v < 0) continue;
    if (nibble < 0) {
      nibble = v;
    } else {
      out.push_back(static_cast<std::uint8_t>(nibble << 4 | v));
      nibble = -1;
    }
  }
  return out;
}

Bytes encode(const Message& m, std::uint8_t seq) {
  FrameBuffer buf{};
  const std::size_t n = encode_message(m, seq, buf);
  return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

struct Captured {
  std::uint8_t type;
  std::uint8_t seq;
  Bytes payload;
  friend bool operator==(const Captured&, const Captured&) = default;
};

std::vector<Captured> feed_all(FrameDecoder& d, const Bytes& bytes, std::size_t chunk = SIZE_MAX) {
  std::vector<Captured> got;
  for (std::size_t i = 0; i < bytes.size(); i += chunk) {
    const std::size_t n = std::min(chunk, bytes.size() - i);
    d.feed(std::span<const std::uint8_t>(bytes.data() + i, n), [&](const FrameView& f) {
      got.push_back({f.type, f.seq, Bytes(f.payload.begin(), f.payload.end())});
    });
  }
  return got;
}

Captured captured_of(const Bytes& frame) {
  return {frame[3], frame[4], Bytes(frame.begin() + 6, frame.end() - 2)};
}

TEST(Crc16, CheckValueOf123456789Is0x29B1) {
  const std::string_view s = "123456789";
  const auto* p = reinterpret_cast<const std::uint8_t*>(s.data());
  EXPECT_EQ(crc16_ccitt_false({p, s.size()}), 0x29B1);
  // Continuing from a partial result gives the same value as one pass.
  EXPECT_EQ(crc16_ccitt_false({p + 4, 5}, crc16_ccitt_false({p, 4})), 0x29B1);
  EXPECT_EQ(crc16_ccitt_false({}), 0xFFFF);
}

// Golden vectors: the same bytes are printed in docs/protocol.md.
TEST(FrameCodec, HelloEncodesToGoldenBytes) {
  EXPECT_EQ(encode(Hello{}, 0), hex("A5 5A 01 01 00 00 44 C5"));
}

TEST(FrameCodec, LinkConfigEncodesToGoldenBytes) {
  EXPECT_EQ(encode(LinkConfig{1'000'000, TelemetryMode::full}, 1), hex("A5 5A 01 02 01 05 40 42 0F 00 00 3A 39"));
}

TEST(FrameCodec, ReferenceEncodesToGoldenBytesWithOffsetBinarySigns) {
  const Reference r{7, {ControlMode::angle, 90'000}, {ControlMode::rate, -100'000}};
  EXPECT_EQ(encode(r, 3), hex("A5 5A 01 10 03 0B 07 01 90 5F 01 80 02 60 79 FE 7F 77 C7"));
}

TEST(FrameCodec, ServoTelemetryEncodesToGoldenBytes) {
  const ServoTelemetry t{ServoId::x, 1'000'000, test::sample_servo_state()};
  EXPECT_EQ(encode(t, 0x2A), hex("A5 5A 01 90 2A 15 40 42 0F 00 01 02 00 08 80 38 01 80 06 7F 7D 80 01 20 BF 02 80 "
                                 "ED 42"));
}

TEST(FrameCodec, CalibratedOutputGoldenVectors) {
  // gyr2 and acc2 (sensor byte 0x13), float32 little-endian.
  const ImuCalibrated c{0x0102, kImuSensorGyr2, kImuSensorAcc2, {1.0f, -2.0f, 0.5f}, {-1.0f, 0.25f, 0.0f}};
  EXPECT_EQ(encode(c, 7), hex("A5 5A 01 94 07 1B 02 01 13 00 00 80 3F 00 00 00 C0 00 00 00 3F 00 00 80 BF 00 00 80 "
                              "3E 00 00 00 00 D2 08"));
  EXPECT_EQ(encode(ImuOutputConfig{true, kImuSensorGyr1, kImuSensorAcc1}, 0), hex("A5 5A 01 16 00 03 01 02 00 44 14"));
  EXPECT_EQ(encode(ImuOutputStatus{true, ImuOutputState::streaming, kImuSensorGyr1, kImuSensorAcc1, 0x1A2B}, 0),
            hex("A5 5A 01 86 00 06 01 01 02 00 2B 1A 9D A1"));
}

TEST(FrameCodec, CalibratedOutputKeepsNaNAndRefusesUnknownSensors) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  const ImuCalibrated c{9, kImuSensorGyr1, kNoSensor, {0.1f, 0.2f, 0.3f}, {kNan, kNan, kNan}};
  const Bytes f = encode(c, 0);
  const Bytes payload(f.begin() + 6, f.end() - 2);
  EXPECT_EQ(payload[2], 0xF2);  // accelerometer not in the blob
  auto d = decode_message({f[3], 0, payload});
  ASSERT_TRUE(d) << d.error().message;
  const auto& got = std::get<ImuCalibrated>(*d);
  EXPECT_EQ(got.accel_sensor, kNoSensor);
  EXPECT_EQ(got.gyro_rad_s, c.gyro_rad_s);
  for (float v : got.accel_m_s2) EXPECT_TRUE(std::isnan(v));

  Bytes bad = payload;
  bad[2] = 0x04;  // "gyro" 4 is the magnetometer
  EXPECT_EQ(decode_message({f[3], 0, bad}).error().code, imucal::Errc::invalid_data);
  const auto config = static_cast<std::uint8_t>(MessageType::imu_output_config);
  EXPECT_EQ(decode_message({config, 0, Bytes{2, 2, 0}}).error().code, imucal::Errc::invalid_data);
  EXPECT_EQ(decode_message({config, 0, Bytes{1, 0, 0}}).error().code, imucal::Errc::invalid_data);
  EXPECT_EQ(decode_message({config, 0, Bytes{1, 3, 2}}).error().code, imucal::Errc::invalid_data);
  EXPECT_TRUE(decode_message({config, 0, Bytes{0, 3, 1}}));
  FrameBuffer buf{};
  EXPECT_THROW(encode_message(ImuOutputConfig{true, kNoSensor, kImuSensorAcc1}, 0, buf), std::invalid_argument);
}

TEST(FrameCodec, ServoYTelemetryUsesItsOwnType) {
  const ServoTelemetry t{ServoId::y, 1, test::sample_servo_state()};
  EXPECT_EQ(encode(t, 0)[3], static_cast<std::uint8_t>(MessageType::servo_y_telemetry));
}

TEST(FrameCodec, EveryMessageTypeRoundTripsThroughTheDecoder) {
  const auto messages = test::one_of_each();
  for (const auto& m : messages) {
    const Bytes frame = encode(m, 200);
    const MessageType type = message_type(m);
    SCOPED_TRACE(std::string(to_string(type)));
    if (type != MessageType::imu_calibration_chunk && type != MessageType::imu_calibration_readback) {
      EXPECT_EQ(frame.size(), kFrameOverheadBytes + *payload_size(type));
    }
    FrameDecoder d;
    const auto got = feed_all(d, frame);
    ASSERT_EQ(got.size(), 1u);
    const auto decoded = decode_message({got[0].type, got[0].seq, got[0].payload});
    ASSERT_TRUE(decoded.has_value()) << decoded.error().message;
    EXPECT_EQ(*decoded, m);
    EXPECT_EQ(got[0].seq, 200);
  }
}

TEST(FrameCodec, EncodeRejectsACalibrationChunkOutsideItsBlob) {
  ImuCalibrationChunk c;
  c.total_bytes = 10;
  c.offset = 8;
  c.length = 4;
  FrameBuffer buf{};
  EXPECT_THROW(encode_message(c, 0, buf), std::invalid_argument);
  c.length = 0;
  EXPECT_THROW(encode_message(c, 0, buf), std::invalid_argument);
}

TEST(FrameCodec, EncodeRejectsATooSmallBuffer) {
  std::array<std::uint8_t, 20> small{};
  EXPECT_THROW(encode_message(ImuData{}, 0, small), std::invalid_argument);
}

TEST(FrameCodec, DecodeMessageRejectsWrongLengthUnknownTypeAndBadEnums) {
  const Bytes ok = encode(Reference{1, {ControlMode::angle, 1}, {ControlMode::none, 0}}, 0);
  Bytes payload(ok.begin() + 6, ok.end() - 2);

  auto shorter = payload;
  shorter.pop_back();
  auto r = decode_message({0x10, 0, shorter});
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);

  r = decode_message({0x7F, 0, payload});
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, imucal::Errc::unsupported);

  auto bad_mode = payload;
  bad_mode[1] = 4;  // x mode
  r = decode_message({0x10, 0, bad_mode});
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);

  const Bytes chunk_outside = {1, 10, 0, 8, 0, 1, 2, 3};  // total 10, offset 8, 3 bytes
  EXPECT_FALSE(decode_message({0x12, 0, chunk_outside}).has_value());
}

TEST(FrameCodec, DecodeMessageNeverFailsUnsafelyOnArbitraryPayloads) {
  std::mt19937 rng(7);
  std::array<std::uint8_t, kMaxPayloadBytes> payload{};
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto len = rng() % (kMaxPayloadBytes + 1);
    for (std::size_t k = 0; k < len; ++k) payload[k] = static_cast<std::uint8_t>(rng());
    const auto type = static_cast<std::uint8_t>(i % 2 ? rng() : 0x80 | (rng() % 0x20));
    if (decode_message({type, 0, {payload.data(), len}})) ++accepted;
  }
  EXPECT_GT(accepted, 0);  // some random payloads do have a valid length for their type
}

TEST(FrameDecoder, DeliversFramesFedOneByteAtATime) {
  const auto messages = test::one_of_each();
  Bytes stream;
  std::vector<Captured> expected;
  for (const auto& m : messages) {
    const Bytes f = encode(m, 5);
    expected.push_back(captured_of(f));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  FrameDecoder d;
  EXPECT_EQ(feed_all(d, stream, 1), expected);
  EXPECT_EQ(d.stats().good, messages.size());
  EXPECT_EQ(d.stats().corrupt, 0u);
  EXPECT_EQ(d.stats().bytes_discarded, 0u);
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(FrameDecoder, ResynchronisesAfterGarbageThatContainsSyncBytes) {
  const Bytes a = encode(Reference{}, 0);
  const Bytes b = encode(Hello{}, 0);
  const Bytes c = encode(Reference{}, 1);
  // A reference header with the wrong length, a version-2 header, then a plausible
  // reference header whose 11-byte payload runs into the next frame.
  const Bytes garbage = hex("00 A5 A5 5A 01 10 A5 5A 02 FF 13 A5 5A 01 10 00 0B");
  Bytes stream = garbage;
  stream.insert(stream.end(), a.begin(), a.end());
  stream.insert(stream.end(), garbage.begin(), garbage.end());
  stream.insert(stream.end(), b.begin(), b.end());
  stream.insert(stream.end(), c.begin(), c.end());
  for (std::size_t chunk : {std::size_t{1}, std::size_t{3}, std::size_t{1000}}) {
    FrameDecoder d;
    const auto got = feed_all(d, stream, chunk);
    ASSERT_EQ(got.size(), 3u) << "chunk " << chunk;
    EXPECT_EQ(got[0], captured_of(a));
    EXPECT_EQ(got[1], captured_of(b));
    EXPECT_EQ(got[2], captured_of(c));
    EXPECT_EQ(d.stats().bytes_discarded, 2 * garbage.size());
    EXPECT_EQ(d.stats().header_errors, 4u);
    EXPECT_EQ(d.stats().crc_errors, 2u);
  }
}

TEST(FrameDecoder, RejectsAKnownTypeWithTheWrongLengthAtOnce) {
  const Bytes a = encode(Hello{}, 0);
  Bytes stream = hex("A5 5A 01 92 00 05");  // imu_data is 58 bytes, not 5
  stream.insert(stream.end(), a.begin(), a.end());
  FrameDecoder d;
  EXPECT_EQ(feed_all(d, stream).size(), 1u);
  EXPECT_EQ(d.stats().header_errors, 1u);
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(FrameDecoder, DeliversAnUnknownTypeWithValidCrcForTheMessageLayerToRefuse) {
  const Bytes payload = {1, 2, 3};
  FrameBuffer buf{};
  const std::size_t n = encode_frame(0x7E, 9, payload, buf);
  FrameDecoder d;
  const auto got = feed_all(d, Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)));
  ASSERT_EQ(got.size(), 1u);
  const auto m = decode_message({got[0].type, got[0].seq, got[0].payload});
  ASSERT_FALSE(m.has_value());
  EXPECT_EQ(m.error().code, imucal::Errc::unsupported);
}

TEST(FrameDecoder, CountsABitFlipAsCrcErrorAndKeepsTheNextFrame) {
  Bytes a = encode(ImuData{}, 0);
  const Bytes b = encode(ImuData{}, 1);
  a[20] ^= 0x10;
  Bytes stream = a;
  stream.insert(stream.end(), b.begin(), b.end());
  FrameDecoder d;
  const auto got = feed_all(d, stream);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0], captured_of(b));
  EXPECT_EQ(d.stats().crc_errors, 1u);
  EXPECT_EQ(d.stats().corrupt, 1u);
  EXPECT_EQ(d.stats().bytes_discarded, a.size());
}

TEST(FrameDecoder, APartialFrameFollowedByAWholeOneLosesOnlyThePartial) {
  const Bytes a = encode(ServoTelemetry{}, 0);
  const Bytes b = encode(ServoTelemetry{}, 1);
  Bytes stream(a.begin(), a.begin() + 10);  // cut mid-payload: its len swallows b's start
  stream.insert(stream.end(), b.begin(), b.end());
  FrameDecoder d;
  const auto got = feed_all(d, stream, 7);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0], captured_of(b));
  EXPECT_EQ(d.stats().bytes_discarded, 10u);
}

TEST(FrameDecoder, RejectsAnOversizedLengthAsHeaderError) {
  Bytes stream = hex("A5 5A 01 90 00 FF");
  const Bytes b = encode(Hello{}, 0);
  stream.insert(stream.end(), b.begin(), b.end());
  FrameDecoder d;
  EXPECT_EQ(feed_all(d, stream).size(), 1u);
  EXPECT_EQ(d.stats().header_errors, 1u);
}

TEST(FrameDecoder, KeepsAnUndecidedTailUntilMoreBytesArrive) {
  const Bytes a = encode(ImuData{}, 0);
  FrameDecoder d;
  EXPECT_TRUE(feed_all(d, Bytes(a.begin(), a.end() - 1)).empty());
  EXPECT_EQ(d.buffered_bytes(), a.size() - 1);
  EXPECT_EQ(feed_all(d, Bytes(a.end() - 1, a.end())).size(), 1u);
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(FrameDecoder, CountsSequenceGapsPerTypeAcrossWraparound) {
  FrameDecoder d;
  Bytes stream;
  auto add = [&](const Message& m, std::uint8_t seq) {
    const Bytes f = encode(m, seq);
    stream.insert(stream.end(), f.begin(), f.end());
  };
  const ServoTelemetry x{ServoId::x, 0, {}};
  const ServoTelemetry y{ServoId::y, 0, {}};
  add(x, 254);
  add(y, 10);
  add(x, 255);
  add(x, 0);    // wrap: no drop
  add(y, 11);
  add(x, 3);    // 1, 2 lost
  add(y, 250);  // 12…249 lost: 238
  add(x, 3);    // duplicate
  add(y, 4);    // 251…255, 0…3 lost across the wrap: 9
  feed_all(d, stream);
  EXPECT_EQ(d.stats().good, 9u);
  EXPECT_EQ(d.dropped(static_cast<std::uint8_t>(MessageType::servo_x_telemetry)), 2u);
  EXPECT_EQ(d.dropped(static_cast<std::uint8_t>(MessageType::servo_y_telemetry)), 238u + 9u);
  EXPECT_EQ(d.stats().dropped, 2u + 238u + 9u);
  EXPECT_EQ(d.stats().duplicates, 1u);
}

TEST(FrameDecoder, ResetForgetsPartialFrameAndSequenceHistory) {
  FrameDecoder d;
  feed_all(d, encode(Hello{}, 10));
  const Bytes a = encode(Hello{}, 0);
  feed_all(d, Bytes(a.begin(), a.begin() + 4));
  d.reset();
  EXPECT_EQ(d.buffered_bytes(), 0u);
  feed_all(d, encode(Hello{}, 50));
  EXPECT_EQ(d.stats().dropped, 0u);
  d.reset_stats();
  EXPECT_EQ(d.stats(), DecoderStats{});
}

TEST(FrameDecoder, RefusesReentrantFeedFromItsHandler) {
  FrameDecoder d;
  const Bytes a = encode(Hello{}, 0);
  bool threw = false;
  d.feed(a, [&](const FrameView&) {
    try {
      d.feed(a, [](const FrameView&) {});
    } catch (const std::logic_error&) {
      threw = true;
    }
  });
  EXPECT_TRUE(threw);
  // The decoder stays usable afterwards.
  EXPECT_EQ(feed_all(d, encode(Hello{}, 1)).size(), 1u);
}

TEST(FrameDecoder, AcceptsAConstHandler) {
  FrameDecoder d;
  int calls = 0;
  const auto handler = [&calls](const FrameView&) { ++calls; };
  d.feed(encode(Hello{}, 0), handler);
  EXPECT_EQ(calls, 1);
}

TEST(FrameEncoder, CountsSequencePerType) {
  FrameEncoder e;
  FrameBuffer buf{};
  e.encode(Hello{}, buf);
  e.encode(Hello{}, buf);
  e.encode(ServoTelemetry{ServoId::y, 0, {}}, buf);
  EXPECT_EQ(buf[4], 0);
  EXPECT_EQ(e.next_seq(MessageType::hello), 2);
  EXPECT_EQ(e.next_seq(MessageType::servo_y_telemetry), 1);
  EXPECT_EQ(e.next_seq(MessageType::servo_x_telemetry), 0);
}

// Property: with seeded random corruption (bit flips, truncation, garbage between
// frames) and random read sizes, exactly the intact frames come out, in order, and
// every corrupted frame is counted as a sequence gap.
TEST(FrameDecoderProperty, EveryIntactFrameDecodesAndEveryCorruptedOneIsCounted) {
  for (const unsigned seed : {1u, 2u, 3u, 4u, 5u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    FrameEncoder enc;
    Bytes stream;
    std::vector<Captured> intact;
    std::size_t intact_bytes = 0;
    std::size_t corrupted = 0;
    constexpr int kFrames = 3000;
    std::array<bool, 256> seen{};
    for (int i = 0; i < kFrames; ++i) {
      FrameBuffer buf{};
      const std::size_t n = enc.encode(test::random_message(rng), buf);
      Bytes f(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
      // The last frames stay intact so every loss is followed by a seq step.
      // The first frame of each type too, so the decoder has a seq to count from.
      const auto type = f[3];
      const bool must_keep = i >= kFrames - 20 || !seen[type];
      seen[type] = true;
      const unsigned roll = must_keep ? 100 : rng() % 100;
      if (roll < 6) {  // 1–3 bit flips: CRC-16/CCITT detects them all at these lengths
        const unsigned flips = 1 + rng() % 3;
        std::vector<std::size_t> bits;
        while (bits.size() < flips) {
          const std::size_t b = rng() % (f.size() * 8);
          if (std::find(bits.begin(), bits.end(), b) == bits.end()) bits.push_back(b);
        }
        for (auto b : bits) f[b / 8] ^= static_cast<std::uint8_t>(1u << (b % 8));
        ++corrupted;
      } else if (roll < 9) {  // truncated
        // At least 3 bytes go: losing only a last byte equal to the next frame's first
        // (A5, 1 in 256) is the same stream as losing that frame's sync byte instead.
        f.resize(1 + rng() % (f.size() - 3));
        ++corrupted;
      } else {
        intact.push_back(captured_of(f));
        intact_bytes += f.size();
      }
      stream.insert(stream.end(), f.begin(), f.end());
      if (rng() % 100 < 5) {  // garbage between frames, sync bytes likely
        const std::size_t g = 1 + rng() % 40;
        for (std::size_t k = 0; k < g; ++k) {
          const unsigned pick = rng() % 4;
          stream.push_back(pick == 0 ? kSync0 : pick == 1 ? kSync1 : static_cast<std::uint8_t>(rng()));
        }
      }
    }
    FrameDecoder d;
    std::vector<Captured> got;
    for (std::size_t i = 0; i < stream.size();) {
      const std::size_t n = std::min<std::size_t>(1 + rng() % 300, stream.size() - i);
      d.feed(std::span<const std::uint8_t>(stream.data() + i, n), [&](const FrameView& f) {
        got.push_back({f.type, f.seq, Bytes(f.payload.begin(), f.payload.end())});
        EXPECT_TRUE(decode_message(f).has_value());
      });
      i += n;
    }
    ASSERT_EQ(got.size(), intact.size());
    for (std::size_t k = 0; k < got.size(); ++k) {
      if (!(got[k] == intact[k])) {
        ADD_FAILURE() << "frame " << k << ": got type " << int(got[k].type) << " seq " << int(got[k].seq)
                      << " len " << got[k].payload.size() << ", expected type " << int(intact[k].type)
                      << " seq " << int(intact[k].seq) << " len " << intact[k].payload.size();
        break;
      }
    }
    EXPECT_EQ(d.stats().good, intact.size());
    EXPECT_EQ(d.stats().dropped, corrupted);
    EXPECT_EQ(d.stats().duplicates, 0u);
    EXPECT_EQ(d.stats().bytes_discarded, stream.size() - intact_bytes);
    EXPECT_EQ(d.stats().bytes_fed, stream.size());
    EXPECT_GT(d.stats().corrupt, 0u);
  }
}

}  // namespace
}  // namespace gimbal

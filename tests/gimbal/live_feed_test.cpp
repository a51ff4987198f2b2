#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gimbal/live_feed.hpp>

namespace gimbal {
namespace {

// A name no other test (or a running gimbal-ctl) uses.
std::string unique_name(const char* what) {
  return std::string(kLiveFeedPrefix) + "test:" + what + ":" + std::to_string(::getpid());
}

TelemetrySample sample(std::uint64_t k) {
  TelemetrySample s;
  s.t_device_s = 10.0 + static_cast<double>(k) * 0.004;
  s.x.valid = true;
  s.x.mode = ControlMode::rate;
  s.x.sample_seq = static_cast<std::uint16_t>(k);
  s.x.rate_ref_rad_s = 1.0;
  s.x.angle_meas_rad = 0.001 * static_cast<double>(k);
  s.y.valid = k % 7 != 3;
  s.y.mode = ControlMode::angle;
  s.imu.valid = true;
  s.imu.fresh = true;
  s.imu.data_index = static_cast<std::uint16_t>(k);
  s.imu.acc1_lsb = {1, -2, 16384};
  s.imu.comp_lsb = {-2048, 0, 2047};
  s.imu.temp_mpu6050_c = 31.5;
  return s;
}

std::vector<TelemetrySample> samples(std::uint64_t from, std::uint64_t n) {
  std::vector<TelemetrySample> v;
  for (std::uint64_t k = from; k < from + n; ++k) v.push_back(sample(k));
  return v;
}

// Reads what is there now; returns the samples' feed sequence numbers.
std::vector<std::uint64_t> drain(LiveFeedReader& r, LiveHello* hello = nullptr, LiveStatus* status = nullptr) {
  std::vector<std::uint64_t> seqs;
  for (;;) {
    auto m = r.next(0);
    EXPECT_TRUE(m) << m.error().what();
    if (!m || !*m) break;
    if (auto* h = std::get_if<LiveHello>(&**m)) {
      if (hello) *hello = *h;
    } else if (auto* st = std::get_if<LiveStatus>(&**m)) {
      if (status) *status = *st;
    } else {
      const auto& s = std::get<LiveSamples>(**m);
      for (std::size_t i = 0; i < s.samples.size(); ++i) {
        seqs.push_back(s.first_seq + i);
        EXPECT_EQ(s.samples[i].imu.data_index, static_cast<std::uint16_t>(s.first_seq + i));
      }
    }
  }
  return seqs;
}

TEST(LiveFeedWire, EverySampleFieldRoundTrips) {
  LiveSamples in;
  in.first_seq = 123456789;
  in.samples = samples(5, 3);
  in.samples[1].x.current_a = NAN;
  in.samples[2].imu.valid = false;
  auto out = decode_live_message(encode_live_message(in));
  ASSERT_TRUE(out) << out.error().what();
  const auto& s = std::get<LiveSamples>(*out);
  EXPECT_EQ(s.first_seq, in.first_seq);
  ASSERT_EQ(s.samples.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto &a = in.samples[i], &b = s.samples[i];
    EXPECT_EQ(a.t_device_s, b.t_device_s);
    EXPECT_EQ(a.x.valid, b.x.valid);
    EXPECT_EQ(a.x.mode, b.x.mode);
    EXPECT_EQ(a.x.sample_seq, b.x.sample_seq);
    EXPECT_EQ(a.x.angle_meas_rad, b.x.angle_meas_rad);
    EXPECT_EQ(std::isnan(a.x.current_a), std::isnan(b.x.current_a));
    EXPECT_EQ(a.y.valid, b.y.valid);
    EXPECT_EQ(a.y.mode, b.y.mode);
    EXPECT_EQ(a.imu.valid, b.imu.valid);
    EXPECT_EQ(a.imu.data_index, b.imu.data_index);
    EXPECT_EQ(a.imu.acc1_lsb, b.imu.acc1_lsb);
    EXPECT_EQ(a.imu.comp_lsb, b.imu.comp_lsb);
    EXPECT_EQ(a.imu.temp_mpu6050_c, b.imu.temp_mpu6050_c);
  }
  LiveHello h{"serial:/dev/pts/3@1000000", "profile p.txt", TelemetryMode::reduced, 125.0, 4242};
  auto hh = decode_live_message(encode_live_message(h));
  ASSERT_TRUE(hh);
  EXPECT_EQ(std::get<LiveHello>(*hh).device, h.device);
  EXPECT_EQ(std::get<LiveHello>(*hh).telemetry, TelemetryMode::reduced);
  EXPECT_EQ(std::get<LiveHello>(*hh).pid, 4242);
  LiveStatus st;
  st.missed_samples = 7;
  st.link_up = true;
  auto ss = decode_live_message(encode_live_message(st));
  ASSERT_TRUE(ss);
  EXPECT_EQ(std::get<LiveStatus>(*ss).missed_samples, 7u);
  EXPECT_TRUE(std::get<LiveStatus>(*ss).link_up);
}

TEST(LiveFeedWire, RefusesTruncatedForeignAndOutOfRangeMessages) {
  auto bytes = encode_live_message(LiveSamples{0, samples(0, 2)});
  for (std::size_t cut : {std::size_t{0}, std::size_t{3}, std::size_t{12}, bytes.size() - 1}) {
    auto r = decode_live_message(std::span(bytes.data(), cut));
    ASSERT_FALSE(r) << cut;
    EXPECT_EQ(r.error().code, Errc::parse_error);
  }
  auto foreign = bytes;
  foreign[0] ^= 0xff;
  EXPECT_FALSE(decode_live_message(foreign));
  auto bad_mode = encode_live_message(LiveSamples{0, samples(0, 1)});
  bad_mode[4 + 1 + 8 + 4 + 8 + 1] = 9;  // servo X's mode byte
  ASSERT_FALSE(decode_live_message(bad_mode));
  EXPECT_NE(decode_live_message(bad_mode).error().message.find("out of range"), std::string::npos);
}

TEST(LiveFeedName, NamesTheDeviceNotItsSpelling) {
  auto a = live_feed_name("serial:/dev/null@1000000");
  auto b = live_feed_name("/dev/null");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*a, *b);
  EXPECT_EQ(*a, std::string(kLiveFeedPrefix) + "serial:/dev/null");
  EXPECT_EQ(*live_feed_name("sim", 77), std::string(kLiveFeedPrefix) + "sim:77");
  EXPECT_FALSE(live_feed_name("nonsense:x"));
}

TEST(LiveFeed, TwoReadersGetEverySampleAndTheHello) {
  LiveFeedOptions o;
  o.name = unique_name("two");
  o.hello.job = "manual";
  o.max_samples_per_message = 4;
  auto feed = LiveFeed::open(o);
  ASSERT_TRUE(feed) << feed.error().what();
  const auto feeds = list_live_feeds();
  EXPECT_NE(std::find(feeds.begin(), feeds.end(), o.name), feeds.end());
  // A second publisher of the same device is refused.
  auto again = LiveFeed::open(o);
  ASSERT_FALSE(again);
  EXPECT_EQ(again.error().code, Errc::busy);

  auto r1 = LiveFeedReader::connect(o.name);
  auto r2 = LiveFeedReader::connect(o.name);
  ASSERT_TRUE(r1 && r2);
  (*feed)->publish(samples(0, 10));  // accepts both first
  (*feed)->publish(samples(10, 3));
  LiveHello h1;
  const auto s1 = drain(**r1, &h1);
  const auto s2 = drain(**r2);
  EXPECT_EQ(h1.job, "manual");
  std::vector<std::uint64_t> want(13);
  for (std::uint64_t k = 0; k < 13; ++k) want[k] = k;
  EXPECT_EQ(s1, want);
  EXPECT_EQ(s2, want);
  EXPECT_EQ((*feed)->stats().readers_now, 2u);
  EXPECT_EQ((*feed)->stats().missed_messages, 0u);

  // A reader that leaves is dropped; the other goes on.
  r2->reset();
  (*feed)->publish(samples(13, 1));
  (*feed)->publish(samples(14, 1));
  EXPECT_EQ(drain(**r1), (std::vector<std::uint64_t>{13, 14}));
  EXPECT_EQ((*feed)->stats().readers_now, 1u);

  // The publisher's end ends the readers.
  feed->reset();
  auto end = (*r1)->next(1000);
  ASSERT_FALSE(end);
  EXPECT_EQ(end.error().code, Errc::link_lost);
}

TEST(LiveFeed, ASlowReaderMissesMessagesCountedAndNeverBlocksThePublisher) {
  LiveFeedOptions o;
  o.name = unique_name("slow");
  o.send_buffer_bytes = 4096;  // the kernel's minimum: a few messages
  o.max_samples_per_message = 8;
  auto feed = LiveFeed::open(o);
  ASSERT_TRUE(feed);
  auto slow = LiveFeedReader::connect(o.name);
  auto fast = LiveFeedReader::connect(o.name);
  ASSERT_TRUE(slow && fast);
  // 100 messages of 8 samples (2 KB each), the fast reader drained after each: this
  // would block at the slow reader's full buffer if a send ever waited.
  std::vector<std::uint64_t> got_fast;
  for (int m = 0; m < 100; ++m) {
    (*feed)->publish(samples(static_cast<std::uint64_t>(m) * 8, 8));
    auto s = drain(**fast);
    got_fast.insert(got_fast.end(), s.begin(), s.end());
  }
  EXPECT_EQ(got_fast.size(), 800u);
  const auto got_slow = drain(**slow);
  ASSERT_LT(got_slow.size(), 800u);
  (*feed)->publish_status(LiveStatus{});
  LiveStatus st;
  drain(**slow, nullptr, &st);
  // What the slow reader got plus what it was told it missed is everything.
  EXPECT_EQ(got_slow.size() + st.missed_samples, 800u);
  EXPECT_EQ(st.missed_messages * 8, st.missed_samples);
  EXPECT_EQ(st.samples_published, 800u);
  LiveStatus st_fast;
  drain(**fast, nullptr, &st_fast);
  EXPECT_EQ(st_fast.missed_samples, 0u);
  EXPECT_EQ((*feed)->stats().missed_messages, st.missed_messages);
}

TEST(LiveFeedReader, NoFeedIsUnavailable) {
  auto r = LiveFeedReader::connect(unique_name("nobody"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::unavailable);
}

}  // namespace
}  // namespace gimbal

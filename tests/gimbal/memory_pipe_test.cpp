#include <gimbal/memory_pipe.hpp>

#include <gtest/gtest.h>

#include <bit>
#include <stdexcept>
#include <vector>

namespace {

using gimbal::Errc;
using gimbal::FakeClock;
using gimbal::MemoryPipeOptions;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFar = 3600'000 * kMs;  // a deadline nothing in these tests reaches

std::vector<std::uint8_t> pattern(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(i * 31 + 7);
  return v;
}

// Reads until `n` bytes or a read returns 0 / an error.
std::vector<std::uint8_t> drain(gimbal::ByteStream& s, std::size_t n, std::int64_t deadline_ns) {
  std::vector<std::uint8_t> out(n);
  std::size_t got = 0;
  while (got < n) {
    auto r = s.read(std::span(out).subspan(got), deadline_ns);
    if (!r || *r == 0) break;
    got += *r;
  }
  out.resize(got);
  return out;
}

MemoryPipeOptions fake_options(FakeClock& clock) {
  MemoryPipeOptions o;
  o.clock = &clock;
  o.chunk_bytes = 0;
  return o;
}

TEST(MemoryPipe, RateCapMakes1000BytesAt115200Take86_8Milliseconds) {
  FakeClock clock;
  auto o = fake_options(clock);
  o.baud = 115200;
  auto pipe = gimbal::make_memory_pipe(o);
  const auto data = pattern(1000);
  ASSERT_TRUE(pipe.host->write(data, kFar));
  EXPECT_EQ(drain(*pipe.device, data.size(), kFar), data);
  // 1000 bytes × 10 bits / 115200 bit/s = 86.8055… ms; the pipe rounds once, up.
  EXPECT_EQ(clock.now_ns(), 86'805'556);
}

TEST(MemoryPipe, RateCapReleasesBytesAsTheyFinishOnTheLine) {
  FakeClock clock;
  auto o = fake_options(clock);
  o.baud = 115200;
  auto pipe = gimbal::make_memory_pipe(o);
  ASSERT_TRUE(pipe.host->write(pattern(1000), kFar));
  std::vector<std::uint8_t> buf(1000);
  // At t = 43.4 ms, floor(43.4e-3 × 11520) = 499 whole bytes have arrived.
  auto r = pipe.device->read(buf, 0);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 0u);
  clock.set_ns(43'400'000);
  r = pipe.device->read(buf, clock.now_ns());
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 499u);
}

TEST(MemoryPipe, UnlimitedBaudDeliversAtOnce) {
  FakeClock clock(5 * kMs);
  auto pipe = gimbal::make_memory_pipe(fake_options(clock));
  ASSERT_TRUE(pipe.host->write(pattern(4096), kFar));
  EXPECT_EQ(drain(*pipe.device, 4096, clock.now_ns()).size(), 4096u);
  EXPECT_EQ(clock.now_ns(), 5 * kMs);
}

TEST(MemoryPipe, DeviceToHostComesInFullPacketsOrAfterTheLatencyTimer) {
  FakeClock clock;
  MemoryPipeOptions o;
  o.clock = &clock;  // defaults: 62-byte packets, 16 ms latency timer, unlimited baud
  auto pipe = gimbal::make_memory_pipe(o);
  ASSERT_TRUE(pipe.device->write(pattern(100), kFar));
  std::vector<std::uint8_t> buf(200);
  auto r = pipe.host->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 62u);  // the full packet, at once
  EXPECT_EQ(clock.now_ns(), 0);
  r = pipe.host->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 38u);  // the rest when the latency timer fires
  EXPECT_EQ(clock.now_ns(), 16 * kMs);
}

TEST(MemoryPipe, ChunkingWaitsForTheLastByteOfAPacketOnTheLine) {
  FakeClock clock;
  MemoryPipeOptions o;
  o.clock = &clock;
  o.baud = 115200;
  auto pipe = gimbal::make_memory_pipe(o);
  ASSERT_TRUE(pipe.device->write(pattern(62), kFar));
  std::vector<std::uint8_t> buf(62);
  auto r = pipe.host->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 62u);
  EXPECT_EQ(clock.now_ns(), 5'381'945);  // ceil(620 bits / 115200 bit/s) in ns
}

TEST(MemoryPipe, HostToDeviceIsNotChunked) {
  FakeClock clock;
  MemoryPipeOptions o;
  o.clock = &clock;
  auto pipe = gimbal::make_memory_pipe(o);
  ASSERT_TRUE(pipe.host->write(pattern(1), kFar));
  std::uint8_t b = 0;
  auto r = pipe.device->read({&b, 1}, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 1u);
  EXPECT_EQ(clock.now_ns(), 0);
}

TEST(MemoryPipe, ReadTimeoutAdvancesAFakeClockExactlyToTheDeadline) {
  FakeClock clock(1000);
  auto pipe = gimbal::make_memory_pipe(fake_options(clock));
  std::uint8_t buf[8];
  auto r = pipe.host->read(buf, 1000 + 50 * kMs);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 0u);
  EXPECT_EQ(clock.now_ns(), 1000 + 50 * kMs);
}

struct FaultRun {
  std::vector<std::uint8_t> received;
  gimbal::ByteStreamStats stats;
};

FaultRun run_faults(const gimbal::FaultSchedule& f, const std::vector<std::uint8_t>& data) {
  FakeClock clock;
  auto o = fake_options(clock);
  o.host_to_device = f;
  auto pipe = gimbal::make_memory_pipe(o);
  EXPECT_TRUE(pipe.host->write(data, kFar));
  FaultRun run;
  run.received = drain(*pipe.device, 2 * data.size(), clock.now_ns());
  run.stats = pipe.device->stats();
  return run;
}

TEST(MemoryPipeFaults, DropRemovesBytesReproduciblyForASeed) {
  const auto data = pattern(10000);
  gimbal::FaultSchedule f;
  f.seed = 42;
  f.drop_prob = 0.1;
  const auto a = run_faults(f, data);
  const auto b = run_faults(f, data);
  EXPECT_EQ(a.received, b.received);
  EXPECT_EQ(a.received.size() + a.stats.faults_dropped, data.size());
  // Binomial(10000, 0.1): mean 1000, σ = 30; ±6σ.
  EXPECT_NEAR(static_cast<double>(a.stats.faults_dropped), 1000.0, 180.0);
  f.seed = 43;
  EXPECT_NE(run_faults(f, data).received, a.received);
}

TEST(MemoryPipeFaults, FlipChangesExactlyOneBitOfAffectedBytes) {
  const auto data = pattern(10000);
  gimbal::FaultSchedule f;
  f.seed = 7;
  f.flip_prob = 0.05;
  const auto run = run_faults(f, data);
  ASSERT_EQ(run.received.size(), data.size());
  std::uint64_t changed = 0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const unsigned diff = data[i] ^ run.received[i];
    if (diff == 0) continue;
    ++changed;
    EXPECT_EQ(std::popcount(diff), 1) << "byte " << i;
  }
  EXPECT_EQ(changed, run.stats.faults_flipped);
  EXPECT_NEAR(static_cast<double>(changed), 500.0, 6 * 21.8);  // σ = √(10000·0.05·0.95)
}

TEST(MemoryPipeFaults, InsertAddsBytesAroundTheOriginalSequence) {
  const auto data = pattern(5000);
  gimbal::FaultSchedule f;
  f.seed = 3;
  f.insert_prob = 0.02;
  const auto run = run_faults(f, data);
  ASSERT_GT(run.stats.faults_inserted, 0u);
  EXPECT_EQ(run.received.size(), data.size() + run.stats.faults_inserted);
  // Every inserted byte follows an original one: walking both in step finds all originals in order.
  std::size_t j = 0;
  for (std::size_t i = 0; i < run.received.size() && j < data.size(); ++i)
    if (run.received[i] == data[j]) ++j;
  EXPECT_EQ(j, data.size());
}

TEST(MemoryPipeFaults, StallHoldsBackTheRestOfTheStream) {
  FakeClock clock;
  auto o = fake_options(clock);
  o.host_to_device.stall_at_byte = 10;
  o.host_to_device.stall_ms = 100;
  auto pipe = gimbal::make_memory_pipe(o);
  ASSERT_TRUE(pipe.host->write(pattern(20), kFar));
  std::vector<std::uint8_t> buf(64);
  auto r = pipe.device->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 10u);
  EXPECT_EQ(clock.now_ns(), 0);
  r = pipe.device->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 10u);
  EXPECT_EQ(clock.now_ns(), 100 * kMs);
}

TEST(MemoryPipeFaults, HangupDeliversTheBytesBeforeItThenLinkLostBothWays) {
  FakeClock clock;
  auto o = fake_options(clock);
  o.host_to_device.hangup_at_byte = 5;
  auto pipe = gimbal::make_memory_pipe(o);
  const auto w = pipe.host->write(pattern(10), kFar);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Errc::link_lost);
  std::vector<std::uint8_t> buf(64);
  auto r = pipe.device->read(buf, kFar);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 5u);
  r = pipe.device->read(buf, kFar);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::link_lost);
  const auto back = pipe.device->write(pattern(1), kFar);
  ASSERT_FALSE(back);
  EXPECT_EQ(back.error().code, Errc::link_lost);
  r = pipe.host->read(buf, kFar);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::link_lost);
}

TEST(MemoryPipeOptions, InvalidOptionsAreRejected) {
  MemoryPipeOptions o;
  o.device_to_host.drop_prob = 1.5;
  EXPECT_TRUE(o.validate().has_value());
  EXPECT_THROW(gimbal::make_memory_pipe(o), std::invalid_argument);
  o = {};
  o.baud = -1;
  EXPECT_TRUE(o.validate().has_value());
  EXPECT_FALSE(MemoryPipeOptions{}.validate().has_value());
}

}  // namespace

// Decoder and encoder throughput: bytes per second over a recorded-like stream of
// full-mode telemetry, clean and with 1 % of frames corrupted.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include <gimbal/can_codec.hpp>
#include <gimbal/frame_codec.hpp>

namespace {

std::vector<std::uint8_t> telemetry_stream(std::size_t ticks, unsigned corrupt_permille) {
  std::mt19937 rng(1);
  gimbal::FrameEncoder enc;
  std::vector<std::uint8_t> out;
  gimbal::FrameBuffer buf{};
  auto put = [&](const gimbal::Message& m) {
    const std::size_t n = enc.encode(m, buf);
    if (rng() % 1000 < corrupt_permille) buf[rng() % n] ^= 0x04;
    out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  };
  for (std::size_t t = 0; t < ticks; ++t) {
    gimbal::ServoTelemetry x{gimbal::ServoId::x, static_cast<std::uint32_t>(t * 4000), {}};
    x.state.sample_seq = static_cast<std::uint16_t>(t);
    x.state.position_ticks = static_cast<std::uint16_t>(t % 4096);
    gimbal::ServoTelemetry y = x;
    y.servo = gimbal::ServoId::y;
    gimbal::ImuData imu{static_cast<std::uint32_t>(t * 4000 + 100), 0, {}};
    imu.sample.data_index = static_cast<std::uint16_t>(t);
    imu.sample.gyr1_lsb = {static_cast<std::int16_t>(rng()), 2, 3};
    put(x);
    put(y);
    put(imu);
  }
  return out;
}

void decode(benchmark::State& state, unsigned corrupt_permille) {
  const auto stream = telemetry_stream(20000, corrupt_permille);
  const auto chunk = static_cast<std::size_t>(state.range(0));
  std::uint64_t frames = 0;
  for (auto _ : state) {
    gimbal::FrameDecoder d;
    for (std::size_t i = 0; i < stream.size(); i += chunk) {
      const std::size_t n = std::min(chunk, stream.size() - i);
      d.feed(std::span<const std::uint8_t>(stream.data() + i, n),
             [&](const gimbal::FrameView& f) { frames += f.payload.size() > 0; });
    }
    benchmark::DoNotOptimize(frames);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * stream.size()));
}

void BM_DecodeFramesClean(benchmark::State& state) { decode(state, 0); }
void BM_DecodeFramesOnePercentCorrupt(benchmark::State& state) { decode(state, 10); }
// Chunk sizes: 1 byte (worst case), 62 (a 16 ms FTDI lump at 115200 is ~184 B), 4096.
BENCHMARK(BM_DecodeFramesClean)->Arg(1)->Arg(62)->Arg(4096);
BENCHMARK(BM_DecodeFramesOnePercentCorrupt)->Arg(62)->Arg(4096);

void BM_DecodeFramesAndMessages(benchmark::State& state) {
  const auto stream = telemetry_stream(20000, 0);
  std::uint64_t ok = 0;
  for (auto _ : state) {
    gimbal::FrameDecoder d;
    d.feed(stream, [&](const gimbal::FrameView& f) { ok += gimbal::decode_message(f).has_value(); });
    benchmark::DoNotOptimize(ok);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * stream.size()));
}
BENCHMARK(BM_DecodeFramesAndMessages);

void BM_EncodeImuData(benchmark::State& state) {
  gimbal::FrameEncoder enc;
  gimbal::FrameBuffer buf{};
  gimbal::ImuData imu{};
  std::size_t bytes = 0;
  for (auto _ : state) {
    bytes += enc.encode(imu, buf);
    benchmark::DoNotOptimize(buf);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
}
BENCHMARK(BM_EncodeImuData);

void BM_CanImuSampleEncodeAndAssemble(benchmark::State& state) {
  gimbal::ImuSample s{};
  gimbal::ImuSampleAssembler a;
  std::uint64_t n = 0;
  for (auto _ : state) {
    s.data_index++;
    for (const auto& f : gimbal::encode_imu_sample(s)) n += a.push(f).has_value();
    benchmark::DoNotOptimize(n);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_CanImuSampleEncodeAndAssemble);

}  // namespace

BENCHMARK_MAIN();

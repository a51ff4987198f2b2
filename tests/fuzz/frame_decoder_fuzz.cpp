// Fuzz target: the gateway → PC byte stream. The first input byte picks the
// read size, so resynchronisation across arbitrary chunk boundaries is covered.
#include <cstddef>
#include <cstdint>
#include <gimbal/frame_codec.hpp>
#include <span>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  gimbal::FrameDecoder decoder;
  std::uint64_t decoded = 0;
  for (std::size_t i = 1; i < size; i += chunk) {
    const std::size_t n = i + chunk <= size ? chunk : size - i;
    decoder.feed(std::span<const std::uint8_t>(data + i, n), [&](const gimbal::FrameView& f) {
      if (gimbal::decode_message(f)) ++decoded;
    });
  }
  // Invariant: every frame delivered passed its CRC, so it was counted as good.
  if (decoded > decoder.stats().good) __builtin_trap();
  return 0;
}

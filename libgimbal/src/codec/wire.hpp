#pragma once
// Byte-level readers and writers shared by the UART and CAN codecs. Signed values
// are offset-binary on both links (the seed's convention), so the gateway only
// reorders bytes between them and never changes a value.

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>

namespace gimbal::detail {

enum class ByteOrder { little, big };

template <ByteOrder kOrder>
class WireWriter {
 public:
  explicit WireWriter(std::span<std::uint8_t> out) : out_(out) {}

  void u8(std::uint8_t v) {
    need(1);
    out_[i_++] = v;
  }
  void u16(std::uint16_t v) { put(v, 2); }
  void u32(std::uint32_t v) { put(v, 4); }
  void i16(std::int16_t v) { u16(static_cast<std::uint16_t>(static_cast<std::uint16_t>(v) ^ 0x8000u)); }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v) ^ 0x80000000u); }
  void bytes(std::span<const std::uint8_t> b) {
    need(b.size());
    for (std::uint8_t v : b) out_[i_++] = v;
  }
  std::size_t size() const noexcept { return i_; }

 private:
  void need(std::size_t k) const {
    if (out_.size() - i_ < k) throw std::invalid_argument("gimbal codec: output buffer too small");
  }
  void put(std::uint32_t v, int n) {
    need(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
      const int shift = kOrder == ByteOrder::little ? 8 * k : 8 * (n - 1 - k);
      out_[i_++] = static_cast<std::uint8_t>(v >> shift);
    }
  }
  std::span<std::uint8_t> out_;
  std::size_t i_ = 0;
};

// Reads past the end yield 0 and set a sticky failure flag, so decoders check once.
template <ByteOrder kOrder>
class WireReader {
 public:
  explicit WireReader(std::span<const std::uint8_t> in) noexcept : in_(in) {}

  std::uint8_t u8() noexcept { return static_cast<std::uint8_t>(get(1)); }
  std::uint16_t u16() noexcept { return static_cast<std::uint16_t>(get(2)); }
  std::uint32_t u32() noexcept { return get(4); }
  std::int16_t i16() noexcept { return static_cast<std::int16_t>(u16() ^ 0x8000u); }
  std::int32_t i32() noexcept { return static_cast<std::int32_t>(u32() ^ 0x80000000u); }
  std::span<const std::uint8_t> bytes(std::size_t n) noexcept {
    if (in_.size() - i_ < n) {
      failed_ = true;
      i_ = in_.size();
      return {};
    }
    auto s = in_.subspan(i_, n);
    i_ += n;
    return s;
  }
  bool ok() const noexcept { return !failed_; }
  std::size_t remaining() const noexcept { return in_.size() - i_; }

 private:
  std::uint32_t get(int n) noexcept {
    if (in_.size() - i_ < static_cast<std::size_t>(n)) {
      failed_ = true;
      i_ = in_.size();
      return 0;
    }
    std::uint32_t v = 0;
    for (int k = 0; k < n; ++k) {
      const int shift = kOrder == ByteOrder::little ? 8 * k : 8 * (n - 1 - k);
      v |= static_cast<std::uint32_t>(in_[i_++]) << shift;
    }
    return v;
  }
  std::span<const std::uint8_t> in_;
  std::size_t i_ = 0;
  bool failed_ = false;
};

using LeWriter = WireWriter<ByteOrder::little>;
using LeReader = WireReader<ByteOrder::little>;
using BeWriter = WireWriter<ByteOrder::big>;
using BeReader = WireReader<ByteOrder::big>;

}  // namespace gimbal::detail

#include <gimbal/imu_upload.hpp>

#include <algorithm>
#include <fmt/format.h>
#include <gimbal/frame_codec.hpp>

namespace gimbal {
namespace {

using imucal::Errc;

constexpr std::int64_t kChunkDeadlineNs = 1'000'000'000;

std::string held(const ImuCalibrationStore& s) {
  if (s.blob.empty()) return "the IMU still holds no calibration";
  return fmt::format("the IMU keeps its previous calibration ({} bytes, CRC 0x{:04X})", s.blob.size(), s.crc16);
}

Error with_state(const Error& e, std::string_view what, std::string_view state) {
  Error out = e;
  out.message = fmt::format("{}: {}; {}", what, e.message, state);
  return out;
}

}  // namespace

Result<ImuCalibrationStore> read_imu_calibration(Session& session) {
  auto head = session.read_imu_calibration(0, 0);
  if (!head) return std::unexpected(head.error());
  ImuCalibrationStore out;
  out.capacity_bytes = head->capacity_bytes;
  out.crc16 = head->stored_crc16;
  out.blob.reserve(head->stored_bytes);
  while (out.blob.size() < head->stored_bytes) {
    const auto off = static_cast<std::uint16_t>(out.blob.size());
    const auto n = static_cast<std::uint8_t>(std::min<std::size_t>(kMaxCalibrationChunkBytes, head->stored_bytes - off));
    auto part = session.read_imu_calibration(off, n);
    if (!part) return std::unexpected(part.error());
    if (part->stored_bytes != head->stored_bytes || part->stored_crc16 != head->stored_crc16)
      return imucal::fail(Errc::invalid_data, "the IMU's stored calibration changed while it was read");
    if (part->length != n)
      return imucal::fail(Errc::invalid_data, fmt::format("the IMU sent {} bytes at offset {}, {} were asked for",
                                                          part->length, off, n));
    out.blob.insert(out.blob.end(), part->data.begin(), part->data.begin() + n);
  }
  const std::uint16_t crc = crc16_ccitt_false(out.blob);
  if (!out.blob.empty() && crc != out.crc16)
    return imucal::fail(Errc::invalid_data,
                        fmt::format("the stored calibration read back has CRC 0x{:04X}, the IMU reports 0x{:04X}", crc,
                                    out.crc16));
  return out;
}

Result<UploadReport> upload_imu_calibration(Session& session, std::span<const std::uint8_t> blob,
                                            const UploadOptions& options) {
  if (blob.empty() || blob.size() > kMaxCalibrationBlobBytes)
    return imucal::fail(Errc::invalid_data, fmt::format("a blob of {} bytes (1..{} can be sent)", blob.size(),
                                                        kMaxCalibrationBlobBytes));
  auto before = read_imu_calibration(session);
  if (!before)
    return std::unexpected(with_state(before.error(), "cannot read the IMU's calibration store", "nothing was sent"));
  UploadReport rep;
  rep.bytes = blob.size();
  rep.crc16 = crc16_ccitt_false(blob);
  rep.capacity_bytes = before->capacity_bytes;
  rep.previous = before->blob;
  rep.chunks = (blob.size() + kMaxCalibrationChunkBytes - 1) / kMaxCalibrationChunkBytes;
  if (blob.size() > before->capacity_bytes)
    return imucal::fail(Errc::invalid_data,
                        fmt::format("the calibration is {} bytes, the IMU stores at most {}: nothing was sent; {}",
                                    blob.size(), before->capacity_bytes, held(*before)));
  const auto total = static_cast<std::uint16_t>(blob.size());
  bool stored = false, unanswered = false;
  for (int t = 0; t < std::max(1, options.transfers) && !stored; ++t) {
    rep.transfers = t + 1;
    const auto id = static_cast<std::uint8_t>(t + 1);
    for (std::size_t k = 0; k < rep.chunks; ++k) {
      ImuCalibrationChunk c;
      c.transfer_id = id;
      c.total_bytes = total;
      c.offset = static_cast<std::uint16_t>(k * kMaxCalibrationChunkBytes);
      c.length = static_cast<std::uint8_t>(std::min(kMaxCalibrationChunkBytes, blob.size() - c.offset));
      std::copy_n(blob.begin() + c.offset, c.length, c.data.begin());
      if (auto r = session.send(c, session.clock().now_ns() + kChunkDeadlineNs); !r)
        return std::unexpected(with_state(r.error(), fmt::format("upload stopped after {} of {} chunks", k, rep.chunks),
                                          "no commit was sent, so " + held(*before)));
    }
    auto commit = session.request(ImuCalibrationCommit{id, total, rep.crc16});
    unanswered = false;
    if (commit) {
      stored = true;
    } else if (commit.error().code == Errc::device_nack) {
      continue;  // a chunk was lost: the IMU's CRC did not match; send it all again
    } else if (commit.error().code == Errc::timeout) {
      unanswered = true;
      // The commit or its ack was lost: the stored size and CRC tell which.
      auto now = session.read_imu_calibration(0, 0);
      if (!now)
        return std::unexpected(with_state(commit.error(), "no ack for the commit and no read-back",
                                          "whether the IMU holds the new calibration is unknown"));
      if (now->stored_bytes == blob.size() && now->stored_crc16 == rep.crc16) {
        rep.commit_ack_lost = true;
        stored = true;
      }
    } else {
      return std::unexpected(with_state(commit.error(), "the commit was not answered",
                                        "whether the IMU holds the new calibration is unknown"));
    }
  }
  if (!stored && unanswered)
    return imucal::fail(Errc::timeout, fmt::format("no ack for the commit in {} transfers; the read-back shows that {}",
                                                   rep.transfers, held(*before)));
  if (!stored)
    return imucal::fail(Errc::device_nack,
                        fmt::format("the IMU refused the calibration {} times (its size or CRC did not match: chunks "
                                    "lost on the link); {}",
                                    rep.transfers, held(*before)));
  auto after = read_imu_calibration(session);
  if (!after)
    return std::unexpected(with_state(after.error(), "the IMU acknowledged the calibration but the read-back failed",
                                      "it holds the new calibration unless the ack was wrong"));
  if (after->blob.size() != blob.size() || !std::equal(blob.begin(), blob.end(), after->blob.begin())) {
    std::size_t at = 0;
    while (at < blob.size() && at < after->blob.size() && blob[at] == after->blob[at]) ++at;
    return imucal::fail(Errc::invalid_data,
                        fmt::format("the read-back differs from what was sent at byte {} ({} bytes stored, {} sent)",
                                    at, after->blob.size(), blob.size()));
  }
  return rep;
}

}  // namespace gimbal

#pragma once
// Uploading a calibration blob (imu_calibration_blob.hpp) into the IMU through the
// gateway, and reading back what the IMU stores (docs/protocol.md "Calibration upload").
//
// The IMU keeps the blob it stored last until a commit succeeds: chunks go to a
// receive buffer, and only a commit whose size and CRC match replaces the stored
// blob. So every failure before a successful commit leaves the previous
// calibration in force, and the errors say so; a commit whose ack was lost is
// resolved by reading back the stored CRC.

#include <cstdint>
#include <span>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/session.hpp>

namespace gimbal {

struct ImuCalibrationStore {
  std::uint16_t capacity_bytes = 0;
  std::uint16_t crc16 = 0;          // of `blob` (CRC-16/CCITT-FALSE)
  std::vector<std::uint8_t> blob;   // empty: the IMU holds no calibration
};

struct UploadOptions {
  int transfers = 3;  // whole transfers tried when the IMU refuses the commit (a lost chunk)
};

struct UploadReport {
  std::size_t bytes = 0;
  std::size_t chunks = 0;   // per transfer
  int transfers = 0;        // transfers sent (1 when nothing was lost)
  std::uint16_t crc16 = 0;
  std::uint16_t capacity_bytes = 0;
  std::vector<std::uint8_t> previous;  // what the IMU stored before (empty: nothing)
  bool commit_ack_lost = false;        // the commit's ack never came; the read-back showed it stored
};

// The IMU's stored blob, read in 64-byte pieces; Errc::invalid_data when the bytes
// read do not match the CRC the IMU reports (the link changed them).
GIMBAL_EXPORT Result<ImuCalibrationStore> read_imu_calibration(Session& session);

// Reads the IMU's capacity and current blob; refuses a blob larger than the
// capacity before sending anything (Errc::invalid_data); sends the chunks and the
// commit; sends the whole blob again when the IMU refuses the commit; finally reads
// the stored blob back and compares it byte for byte. Every error message says
// which calibration the IMU holds afterwards.
GIMBAL_EXPORT Result<UploadReport> upload_imu_calibration(Session& session, std::span<const std::uint8_t> blob,
                                                          const UploadOptions& options = {});

}  // namespace gimbal

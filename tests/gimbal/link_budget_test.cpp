#include <gimbal/link_budget.hpp>

#include <gtest/gtest.h>

namespace gimbal {
namespace {

// The figures are exact byte counts, so tolerances only absorb floating point.
constexpr double kTol = 1e-9;

TEST(LinkBudget, FrameSizesMatchTheDocumentedTable) {
  EXPECT_EQ(frame_bytes(MessageType::reference), 19u);
  EXPECT_EQ(frame_bytes(MessageType::servo_x_telemetry), 29u);
  EXPECT_EQ(frame_bytes(MessageType::imu_data), 66u);
  EXPECT_EQ(frame_bytes(MessageType::reduced_sample), 60u);
  EXPECT_EQ(frame_bytes(MessageType::gateway_status), 30u);
}

TEST(LinkBudget, FullTelemetryFitsAt1MbaudAnd500kbaud) {
  EXPECT_NEAR(uplink_bytes_per_s(TelemetryMode::full), (29 + 29 + 66) * 250.0 + 30, kTol);
  EXPECT_LE(link_utilisation(1'000'000, TelemetryMode::full), kMaxLinkUtilisation);
  EXPECT_LE(link_utilisation(500'000, TelemetryMode::full), kMaxLinkUtilisation);
}

TEST(LinkBudget, FullTelemetryDoesNotFitAt115200) {
  // 46 bytes per 4 ms tick is all 115200 8N1 carries; full mode needs 124.
  EXPECT_NEAR(uart_capacity_bytes_per_s(115200) / 250.0, 46.08, kTol);
  EXPECT_GT(link_utilisation(115200, TelemetryMode::full), 1.0);
}

TEST(LinkBudget, ReducedTelemetryFitsAt115200) {
  EXPECT_NEAR(uplink_bytes_per_s(TelemetryMode::reduced), 60 * 125.0 + (29 + 29 + 66) * 5.0 + 30, kTol);
  EXPECT_LE(link_utilisation(115200, TelemetryMode::reduced), kMaxLinkUtilisation);
}

TEST(LinkBudget, CalibratedOutputFitsAtTheFullTelemetryBaudsOnly) {
  EXPECT_EQ(frame_bytes(MessageType::imu_calibrated), 35u);
  EXPECT_NEAR(uplink_bytes_per_s(TelemetryMode::full, kDeviceSampleRateHz, true), (29 + 29 + 66 + 35) * 250.0 + 30,
              kTol);
  // 39 780 B/s: 79.6 % of 500 kbaud, the tightest the design limit allows.
  EXPECT_LE(link_utilisation(500'000, TelemetryMode::full, kDeviceSampleRateHz, true), kMaxLinkUtilisation);
  EXPECT_LE(link_utilisation(1'000'000, TelemetryMode::full, kDeviceSampleRateHz, true), kMaxLinkUtilisation);
  // Not sent in reduced mode: 115200 keeps its budget.
  EXPECT_NEAR(uplink_bytes_per_s(TelemetryMode::reduced, kDeviceSampleRateHz, true),
              uplink_bytes_per_s(TelemetryMode::reduced), kTol);
  // It would not fit there: at 125 Hz beside reduced_sample it overflows 115200.
  EXPECT_GT((uplink_bytes_per_s(TelemetryMode::reduced) + 35 * 125.0) / uart_capacity_bytes_per_s(115200), 1.0);
}

TEST(LinkBudget, DownlinkReferencesFitAt115200) {
  EXPECT_NEAR(downlink_bytes_per_s(), 19 * 250.0, kTol);
  EXPECT_LE(downlink_utilisation(115200), kMaxLinkUtilisation);
}

TEST(LinkBudget, AvrAt16MHzHits500kAnd1MbaudExactly) {
  EXPECT_EQ(avr_uart_baud(500'000).relative_error, 0.0);
  EXPECT_EQ(avr_uart_baud(1'000'000).relative_error, 0.0);
  const auto b115 = avr_uart_baud(115200);
  EXPECT_TRUE(b115.u2x);
  EXPECT_EQ(b115.ubrr, 16);
  EXPECT_NEAR(b115.relative_error, 16e6 / (8 * 17) / 115200 - 1, kTol);  // +2.1 %
}

TEST(LinkBudget, CanBusCarriesOneImuAndBothServosAt250HzBelowTheLimit) {
  EXPECT_EQ(can_frame_bits_worst(8), 135.0);
  EXPECT_EQ(can_frame_bits_worst(0), 55.0);
  EXPECT_LE(can_bus_load(), kMaxLinkUtilisation);
  EXPECT_GT(can_bus_load(1'000'000, 250.0, 3), 1.0);  // three IMUs at 250 Hz do not fit
}

}  // namespace
}  // namespace gimbal

#pragma once
// The Matlab/Octave arrays of a run log (log-format.md "Matlab/Octave export") and
// the run-log columns each holds: one table for the exporter and the reader.

#include <array>
#include <span>
#include <string_view>

namespace imucal::detail {

struct MatlabArray {
  std::string_view name;
  std::array<std::string_view, 3> columns;  // N×1 arrays use columns[0] only
  std::size_t width = 1;                    // 1 → N×1, 3 → N×3
  bool optional = false;  // not in the lab's original list: exported only when recorded
};

inline std::span<const MatlabArray> matlab_arrays() noexcept {
  static constexpr MatlabArray kArrays[] = {
      {"t", {"t"}},
      {"x_control_mode", {"x_control_mode"}},
      {"x_w_ref", {"x_w_ref"}},
      {"x_angle_ref", {"x_angle_ref"}},
      {"x_w_meas", {"x_w_meas"}},
      {"x_angle_meas", {"x_angle_meas"}},
      {"y_control_mode", {"y_control_mode"}},
      {"y_w_ref", {"y_w_ref"}},
      {"y_angle_ref", {"y_angle_ref"}},
      {"y_w_meas", {"y_w_meas"}},
      {"y_angle_meas", {"y_angle_meas"}},
      {"IMU_Acc1", {"acc1_x", "acc1_y", "acc1_z"}, 3},
      {"IMU_Acc2", {"acc2_x", "acc2_y", "acc2_z"}, 3},
      {"IMU_Comp", {"comp_x", "comp_y", "comp_z"}, 3},
      {"IMU_Gyr1", {"gyr1_x", "gyr1_y", "gyr1_z"}, 3},
      {"IMU_Gyr2", {"gyr2_x", "gyr2_y", "gyr2_z"}, 3},
      {"IMU_data_index", {"imu_data_index"}},
      {"IMU_L3G4200D_temp", {"temp_l3g4200d"}},
      {"IMU_MPU6050_temp", {"temp_mpu6050"}},
      {"IMU_SentDataSetNum", {"imu_sent_data_set_num"}},
      {"IMU_abs_p_temp", {"abs_p_temp"}},
      {"IMU_diff_p_temp", {"diff_p_temp"}},
      {"IMU_abs_p", {"abs_p"}},
      {"IMU_diff_p", {"diff_p"}},
      {"x_current", {"x_current"}, 1, true},
      {"x_pwm", {"x_pwm"}, 1, true},
      {"y_current", {"y_current"}, 1, true},
      {"y_pwm", {"y_pwm"}, 1, true},
  };
  return kArrays;
}

}  // namespace imucal::detail

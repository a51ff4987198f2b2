#pragma once
// A recording of one accelerometer and one gyroscope without a gimbal: time and
// raw counts per sample, from a generic numeric table or a run log. The input of
// the static multi-position calibration (static_calibration.hpp) and of the noise
// characterisation (allan.hpp).

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

struct ImuSeries {
  std::vector<double> t_s;                    // strictly increasing, s
  std::vector<Eigen::Vector3d> accel_counts;  // raw accelerometer (any unit: counts or SI)
  std::vector<Eigen::Vector3d> gyro_counts;   // raw gyroscope; same length as t_s, or empty
  std::size_t size() const noexcept { return t_s.size(); }
  IMUCAL_EXPORT double rate_hz() const;  // samples per second from the median step; 0 with < 2 samples
};

// Which 0-based columns of a numeric table hold what. A negative gyro column means
// "no gyroscope" (accelerometer-only tables).
struct TableColumns {
  int time = 0;
  std::array<int, 3> accel{1, 2, 3};
  std::array<int, 3> gyro{4, 5, 6};
  double time_scale_s = 1.0;  // seconds per unit of the time column (1e-9 for ns stamps)
  IMUCAL_EXPORT std::string validate() const;
};

// A numeric table: fields separated by blanks, tabs, commas or semicolons; empty
// lines and lines starting with '#' or '%' are skipped; a first line that is not
// numeric is a header and is skipped. Every data line must have the same number of
// fields. Errc::parse_error names file and line; Errc::io_error when unreadable;
// Errc::invalid_data for non-increasing time or a missing column.
IMUCAL_EXPORT Result<ImuSeries> read_imu_table(const std::filesystem::path& path, const TableColumns& columns = {});
IMUCAL_EXPORT Result<ImuSeries> parse_imu_table(std::string_view text, std::string_view name,
                                                const TableColumns& columns = {});

// imu_tk's layout: two files, each `time x y z`, with the same time stamps.
IMUCAL_EXPORT Result<ImuSeries> read_imu_tables(const std::filesystem::path& accel_path,
                                                const std::filesystem::path& gyro_path);

// From a run log (gimbal-log/1): `t` and the named sensors' raw columns. Rows with a
// missing value, or repeating the previous imu_data_index, are skipped. `gyro` may be
// empty (accelerometer only).
IMUCAL_EXPORT Result<ImuSeries> imu_series_from_log(const RunLog& log, std::string_view accel, std::string_view gyro);

}  // namespace imucal

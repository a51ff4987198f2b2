#pragma once
// A CSV of IMU samples with a header naming its columns, as imucal and similar
// Python tools write them: acc_x..acc_z, gyr_x..gyr_z (or --columns), a time column
// t (s) or a sample index (n_samples, or an unnamed first column) with a rate, and
// an optional label column `part` (imucal's Ferraris sections). Read by
// `imucal-fit ferraris` and by `imucal-fit apply` when its input is not a run log.

#include <string>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/imu_series.hpp>

namespace imucal_fit {

struct NamedImuTable {
  imucal::ImuSeries series;
  std::vector<std::string> labels;      // the `part` column; empty when absent
  std::string index_name;               // header of the first column ("n_samples", "t", ...)
  std::vector<std::string> index_text;  // its fields as written, per row
  bool has_t = false;                   // the time came from a t column (else index / rate)
  std::vector<std::string> notes;       // how the file was read, e.g. its field separator
};

// A named IMU table rather than a run log: not a gimbal-log/1 file (its format line)
// and a header naming acc_x and gyr_x.
bool is_named_imu_table(const std::string& path);

// `columns`: empty, or 0-based t,ax,ay,az,gx,gy,gz (as `imucal-fit static --columns`).
// Without a t column the time is the sample index / rate_hz (0: an error saying so).
imucal::Result<NamedImuTable> read_named_imu_table(const std::string& path, double rate_hz,
                                                   const std::vector<int>& columns = {});

}  // namespace imucal_fit

#pragma once
// Motion profiles (docs/spec/control-files.md): the parser of the three file kinds,
// the seed's chirp, and the trajectory generator that turns either into one
// command per control tick. Pure: no I/O except read_profile(), no clock, no threads.
//
// Files are in degrees and deg/s; everything here is SI (rad, rad/s, s).

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/servo_command.hpp>
#include <imucal/error.hpp>

namespace gimbal {

enum class ProfileKind {
  periodic,   // PERIODIC: rows of (x command, y command, duration), `repeat N`
  seq_angle,  // SEQ_ANGLE: one angle pair per tick at rate_hz
  seq_rate,   // SEQ_RATE: one rate pair per tick at rate_hz
};
// The file IDs: "PERIODIC", "SEQ_ANGLE", "SEQ_RATE".
GIMBAL_EXPORT std::string_view to_string(ProfileKind k) noexcept;
GIMBAL_EXPORT std::optional<ProfileKind> parse_profile_kind(std::string_view s) noexcept;

// The references the gateway takes at most (seed: 250 Hz) and the control tick.
inline constexpr double kControlRateHz = 250.0;

struct PeriodicRow {
  GimbalCommand command;   // SI
  double duration_s = 0.0;
  std::size_t line = 0;    // 1-based line in the file; 0 when generated
};

struct Profile {
  ProfileKind kind = ProfileKind::periodic;
  std::string name;                   // file name (or "chirp"), for messages and log metadata
  int repeat = 1;                     // PERIODIC: the table runs this many times
  double rate_hz = kControlRateHz;    // SEQ_*: rows per second
  std::vector<PeriodicRow> rows;      // PERIODIC
  std::vector<std::array<double, 2>> samples;  // SEQ_*: x, y per row (rad or rad/s)
  std::vector<std::size_t> sample_lines;       // SEQ_*: file line of each sample

  // Total motion time [s] (all repeats).
  GIMBAL_EXPORT double duration_s() const noexcept;
};

struct ProfileParseOptions {
  ControlLimits limits;
  // SEQ_* rate_hz must lie in (0, max_rate_hz]: the gateway takes references at 250 Hz at most.
  double max_rate_hz = kControlRateHz;
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Parses and validates the whole text before anything may move. Errors are
// Errc::parse_error with Error::file = `name`, Error::line the offending line and a
// message giving the reason, e.g.
//   cal.txt:7: x_value: rate 400 deg/s exceeds the limit of 360 deg/s
// Rules: the first non-comment line is the ID (PERIODIC, SEQ_ANGLE, SEQ_RATE; else
// "wrong kind"); `repeat N` (PERIODIC, N ≥ 1) or `rate_hz R` (SEQ_*) may follow it
// once, before the first row; indices start at 1 and increase by 1; values are
// finite numbers within the limits; `-` only with mode none (and none takes `-`);
// time_s > 0; SEQ_ANGLE steps imply a rate (shortest way round × rate_hz) that must
// be within the rate limit; a file needs at least one row.
// Throws std::invalid_argument when options fail validate().
GIMBAL_EXPORT imucal::Result<Profile> parse_profile(std::string_view text, std::string_view name,
                                                    const ProfileParseOptions& options = {});
// Reads the file (Errc::io_error naming it when unreadable), then parse_profile().
GIMBAL_EXPORT imucal::Result<Profile> read_profile(const std::filesystem::path& path,
                                                   const ProfileParseOptions& options = {});

// The seed's decreasing-period square wave (also the gateway's SquareWaveTest):
// between min and max, the period shrinking linearly from period_start_s (longest)
// to period_end_s (shortest) over duration_s; the first period is 2 s longer (its low
// half) so the servo settles; the whole wave runs `repeats` times. Each half period
// is one PeriodicRow; the servos not in the mask get mode none.
struct ChirpOptions {
  bool drive_x = false;
  bool drive_y = true;
  ControlMode mode = ControlMode::angle;  // angle or rate
  double min_value = 0.0;                 // rad or rad/s
  double max_value = 0.0;
  double period_start_s = 1.0;
  double period_end_s = 0.1;
  double duration_s = 10.0;
  int repeats = 1;
  ControlLimits limits;

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

inline constexpr double kChirpSettleExtraS = 2.0;

// A PERIODIC profile named "chirp". Throws std::invalid_argument when options fail validate().
GIMBAL_EXPORT Profile make_chirp(const ChirpOptions& options);

// One tick of a trajectory.
struct Setpoint {
  GimbalCommand command;
  std::size_t row = 0;     // 1-based index of the profile row in force
  std::size_t line = 0;    // its file line (0 when generated)
  int pass = 1;            // 1-based repeat number (PERIODIC)
};

// Profile → one Setpoint per control tick (t = k / tick_rate_hz). PERIODIC rows last
// round(duration_s · tick_rate_hz) ticks (at least one); SEQ_* rows are held for
// 1/rate_hz each (zero-order hold, no interpolation: tools do not resample).
class GIMBAL_EXPORT Trajectory {
 public:
  // Throws std::invalid_argument for an empty profile or tick_rate_hz ≤ 0.
  explicit Trajectory(Profile profile, double tick_rate_hz = kControlRateHz);

  std::int64_t total_ticks() const noexcept { return total_ticks_; }
  double tick_rate_hz() const noexcept { return tick_rate_hz_; }
  double duration_s() const noexcept { return static_cast<double>(total_ticks_) / tick_rate_hz_; }
  const Profile& profile() const noexcept { return profile_; }
  // nullopt once tick ≥ total_ticks() (or tick < 0).
  std::optional<Setpoint> at(std::int64_t tick) const;

 private:
  Profile profile_;
  double tick_rate_hz_;
  std::vector<std::int64_t> row_end_tick_;  // PERIODIC: cumulative end tick of each row, one pass
  std::int64_t pass_ticks_ = 0;
  std::int64_t total_ticks_ = 0;
};

}  // namespace gimbal

#pragma once
// Where `gimbal-ctl zero` keeps the levelled encoder angles between runs: a small
// JSON file, by default $XDG_CONFIG_HOME/gimbal-imucal/zero.json (~/.config/… when
// XDG_CONFIG_HOME is unset). Later runs add the zero to angle references and
// subtract it from recorded angles (<gimbal/servo_command.hpp>, <gimbal/recorder.hpp>).
//
//   {"format": "gimbal-zero/1", "x_deg": 0.0, "y_deg": 12.3, "updated": "2024-05-01T12:00:00Z"}

#include <filesystem>
#include <string>

#include <gimbal/export.hpp>
#include <gimbal/servo_command.hpp>
#include <imucal/error.hpp>

namespace gimbal {

// $XDG_CONFIG_HOME/gimbal-imucal/<file>, else $HOME/.config/gimbal-imucal/<file>, else ./<file>.
GIMBAL_EXPORT std::filesystem::path default_config_path(std::string_view file);

// Errc::io_error when the file cannot be read (a missing file included: callers that
// treat "never zeroed" as zero check std::filesystem::exists first), Errc::parse_error
// naming the file for bad content.
GIMBAL_EXPORT imucal::Result<ZeroOffsets> read_zero_file(const std::filesystem::path& path);
// Creates the parent folder; writes atomically (temporary file + rename).
GIMBAL_EXPORT imucal::Result<void> write_zero_file(const std::filesystem::path& path, const ZeroOffsets& zero,
                                                   std::string_view updated_iso8601);

}  // namespace gimbal

#pragma once
// Output paths checked before the work that fills them (a fit, a recording), and a
// plain text file written with the reason of any failure. The tools call these so a
// typo in a folder name costs no run and is never silent.

#include <filesystem>
#include <string_view>

#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

// Whether a file can be created or replaced at `path`: its folder exists and is a
// folder, `path` is not a folder, and the folder takes a new file (a probe file is
// created and removed at once, so read-only mounts and missing permissions show up
// for root too); an existing regular file must open for writing (it is not changed).
// Devices and pipes (/dev/stdout, /dev/null) are accepted as they are.
// Errc::io_error naming `path`, e.g. "out/cal.json: the folder out does not exist".
IMUCAL_EXPORT Result<void> check_output_file(const std::filesystem::path& path);

// The same for a folder that the writer creates (one level, as mkdir does): an
// existing `dir` must be a folder that takes a new file; otherwise its parent must.
IMUCAL_EXPORT Result<void> check_output_folder(const std::filesystem::path& dir);

// Creates or replaces `path` with `text`; Errc::io_error naming the file and the
// reason (errno) on any failure, including a short write or close().
IMUCAL_EXPORT Result<void> write_text_file(const std::filesystem::path& path, std::string_view text);

}  // namespace imucal

#pragma once
// Pieces the CSV and Matlab run-log readers share once the columns are read:
// the column map of other loggers' files and the messages naming columns.

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/run_log.hpp>

namespace imucal::detail {

// "a, b, c" of at most 8 names, then "... (N columns)"; control bytes as '?'.
std::string name_list(const std::vector<std::string>& names, std::string_view what = "columns");

// True when `name` is among `names` or is the target of a map entry whose source is.
bool provides(const std::vector<std::string>& names, const std::vector<ColumnMap>& map, std::string_view name);

// The file's column a map makes `name` from ("" when `name` is not a target).
std::string_view map_source(const std::vector<ColumnMap>& map, std::string_view name);

// Applies the map in order. Errc::parse_error at `file`:`line` naming the entry for
// a missing source or a target that is already another column of the file.
Result<void> apply_column_map(std::vector<std::string>& names, std::vector<RunLog::Column>& data,
                              const std::vector<ColumnMap>& map, std::string_view file, std::size_t line);

}  // namespace imucal::detail

#pragma once
// Run logs as Matlab/Octave scripts (log-format.md "Matlab/Octave export"): the
// seed's lab software and write_matlab() both write them. Private to the reader.

#include <string_view>

#include <imucal/run_log.hpp>

namespace imucal::detail {

// True when the text reads as a Matlab/Octave script rather than a CSV log: the
// first line that is neither blank nor a `%` comment is an assignment (`name =`,
// `name(…) =`), or the text starts with a `%` comment. CSV comments start with '#'.
bool looks_like_matlab(std::string_view text);

// Evaluates the subset of the language such files use and maps the arrays to
// run-log columns (matlab_arrays.hpp). Numeric matrix literals in any layout
// Octave accepts (blanks or ',' between columns, ';' or line ends between rows,
// `...` continuations, comments, NaN/NA for missing), scalars, indexed
// assignment (`t(5) = …`, `IMU_Acc1(5,:) = […]`), NaN/zeros/ones(r,c),
// reshape, sscanf(…,'%f') over cell arrays of row strings, `(:,k)` slices,
// transposes and `clear`. Anything else is a parse error at its line.
// Arrays must be N×1 (or 1×N) and N×3 with one N; an all-NaN array means "not
// recorded" and gives no column; other variables of N rows become columns of
// their own name, the rest are ignored with one warning. Leading `% key: value`
// comments are metadata. ±Inf is refused (a run log cannot hold it).
Result<RunLog> parse_matlab_log(std::string_view text, std::string_view name, const ReadLogOptions& options,
                                ReadLogReport* report);

}  // namespace imucal::detail

#pragma once
// Rendering the reports' figures (imucal-fit --report, gimbal-ctl identify --report):
// gnuplot found on PATH and run on a folder's render.gp, without a shell.

#include <filesystem>
#include <string>

#include <imucal/error.hpp>

namespace cli {

// The gnuplot executable on PATH, or empty.
std::string find_gnuplot();

// `gnuplot render.gp` in dir (no shell: the folder's name is the user's), output to
// dir/gnuplot.log; an error names that log and quotes its last 600 bytes.
imucal::Result<void> run_gnuplot(const std::string& exe, const std::filesystem::path& dir);

}  // namespace cli

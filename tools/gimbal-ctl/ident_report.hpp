#pragma once
// `gimbal-ctl identify --report DIR`: the Bode figure of each identified servo in the
// layout of imucal-fit's report (data files, a gnuplot script per figure with
// fmt=png|svg, render.gp, index.html).

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/identification.hpp>

namespace gimbal_ctl {

struct IdentAxisReport {
  char axis = 'x';
  std::vector<gimbal::LevelReport> levels;
  std::size_t fit_levels = 1;  // levels 1..fit_levels were fitted together
  std::optional<gimbal::RateLoopModel> model;
  std::optional<gimbal::RateLoopModel> truth;  // the sim's, when known
};

// Writes the folder (created when missing); renders with gnuplot when it is installed.
// Returns "" on success, else what went wrong.
std::string write_ident_report(const std::string& dir, const std::vector<IdentAxisReport>& axes,
                               const std::string& json_text);

}  // namespace gimbal_ctl

// gimbal-ctl run PROFILE: a motion profile file (docs/spec/control-files.md),
// validated whole before anything moves.

#include <fstream>
#include <iostream>
#include <iterator>

#include <fmt/format.h>
#include <gimbal/identification.hpp>
#include <imucal/json_error.hpp>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {

// The servo datasheet (the virtual gimbal's defaults): what --check assumes without --ident.
gimbal::ServoCapability datasheet(const gimbal::ControlLimits& limits) {
  const gimbal::ServoModelOptions o;
  gimbal::ServoCapability c;
  c.accel_limit_rad_s2 = o.max_accel_deg_s2 * gimbal::kDegToRad;
  c.rate_limit_rad_s = std::min(o.max_rate_deg_s * gimbal::kDegToRad, limits.rate_limit_rad_s());
  const double dc = std::abs(gimbal::sim_rate_loop_response(o, 0.0));
  for (double f = 0.01; f < 100.0; f += 0.01)
    if (std::abs(gimbal::sim_rate_loop_response(o, f)) < dc / std::sqrt(2.0)) {
      c.bandwidth_hz = f;
      break;
    }
  return c;
}

// One servo's capability from `gimbal-ctl identify`'s JSON; nullopt (with `why`)
// when the axis is missing, an error message in `why` when the file is bad.
std::optional<gimbal::ServoCapability> from_ident(const nlohmann::json& j, const std::string& path, char axis,
                                                  const gimbal::ServoCapability& fallback, std::string& why,
                                                  bool& bad) {
  const std::string ax(1, axis);
  if (!j.contains("axes") || !j["axes"].is_object()) {
    why = fmt::format("{}: axes: expected an object (gimbal-ctl identify's output)", path);
    bad = true;
    return std::nullopt;
  }
  if (!j["axes"].contains(ax)) {
    why = fmt::format("{}: no servo {} identified: its datasheet values are used", path, ax);
    return std::nullopt;
  }
  const auto& a = j["axes"][ax];
  gimbal::ServoCapability c = fallback;
  const auto number = [&](const char* key, double& v) {
    if (!a.contains(key) || !a[key].is_number() || !(a[key].get<double>() > 0.0)) {
      why = fmt::format("{}: axes.{}.{}: expected a positive number", path, ax, key);
      bad = true;
      return false;
    }
    v = a[key].get<double>();
    return true;
  };
  if (!number("bandwidth_hz", c.bandwidth_hz) || !number("rate_limit_rad_s", c.rate_limit_rad_s)) return std::nullopt;
  if (a.contains("accel_limit_rad_s2") && a["accel_limit_rad_s2"].is_number()) {
    if (!number("accel_limit_rad_s2", c.accel_limit_rad_s2)) return std::nullopt;
  } else {
    // No level saturated: the largest acceleration seen is all that is known (a lower bound).
    if (!number("accel_limit_at_least_rad_s2", c.accel_limit_rad_s2)) return std::nullopt;
    why = fmt::format(
        "{}: servo {}: no acceleration limit measured, the largest acceleration seen ({:.0f} deg/s^2) is "
        "used",
        path, ax, c.accel_limit_rad_s2 * gimbal::kRadToDeg);
  }
  return c;
}

}  // namespace

Command add_run_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("run", "run a PERIODIC, SEQ_ANGLE or SEQ_RATE profile file, recording it");
  static std::string path;
  static bool check_only = false;
  static std::string ident_path;
  static RecordFlags rec;
  app->add_option("PROFILE", path, "the profile file")->required()->check(CLI::ExistingFile);
  auto* check = app->add_flag("--check", check_only,
                              "validate the file, print its length and every row the servos cannot follow (ramps "
                              "over the acceleration limit, rates over the rate limit, rate changes faster than the "
                              "loop's bandwidth); exit 1 when a row is flagged; move nothing");
  app->add_option("--ident", ident_path,
                  "with --check: the servos as `gimbal-ctl identify -o` measured them (default: the servo datasheet)")
      ->check(CLI::ExistingFile)
      ->needs(check)
      ->type_name("IDENT.json");
  add_record_flags(*app, rec);
  app->footer(
      "The whole file is checked first (kind, every line, the limits); a bad file is refused with FILE:LINE: reason\n"
      "and nothing moves. Records unless --no-log.\n"
      "\nExamples:\n  gimbal-ctl -d sim run examples/profiles/calibration.txt --log run.csv --matlab\n"
      "  gimbal-ctl run --check my_profile.txt\n");
  return {app, [&g]() -> int {
            int code = 0;
            auto s = resolve_settings(g, !check_only, code);
            if (!s) return code;
            gimbal::ProfileParseOptions po;
            po.limits = s->limits;
            auto profile = gimbal::read_profile(path, po);
            if (!profile) {
              error(profile.error().what());
              return cli::kRuntimeFailure;
            }
            const auto traj = std::make_shared<gimbal::Trajectory>(*profile);
            const std::size_t rows =
                profile->kind == gimbal::ProfileKind::periodic ? profile->rows.size() : profile->samples.size();
            if (check_only) {
              std::cout << fmt::format("{}: {} with {} rows{}, {:.2f} s\n", path, gimbal::to_string(profile->kind), rows,
                                       profile->repeat > 1 ? fmt::format(" x {} repeats", profile->repeat) : "",
                                       traj->duration_s());
              const gimbal::ServoCapability sheet = datasheet(s->limits);
              std::array<gimbal::ServoCapability, 2> cap = {sheet, sheet};
              if (ident_path.empty()) {
                info(g, fmt::format("no --ident: the servo datasheet is assumed (acceleration limit {:.0f} deg/s^2, "
                                    "rate limit {:.0f} deg/s, bandwidth {:.1f} Hz)",
                                    sheet.accel_limit_rad_s2 * gimbal::kRadToDeg,
                                    sheet.rate_limit_rad_s * gimbal::kRadToDeg, sheet.bandwidth_hz));
              } else {
                nlohmann::json j;
                std::ifstream in(ident_path, std::ios::binary);
                const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
                if (!in && !in.eof()) {
                  error(fmt::format("{}: cannot read", ident_path));
                  return cli::kRuntimeFailure;
                }
                try {
                  j = nlohmann::json::parse(text);
                } catch (const nlohmann::json::parse_error& e) {
                  error(imucal::invalid_json(e.what(), e.byte, text, ident_path).error().what());
                  return cli::kRuntimeFailure;
                } catch (const nlohmann::json::exception& e) {
                  error(imucal::invalid_json(e.what(), ident_path).error().what());
                  return cli::kRuntimeFailure;
                }
                if (!j.is_object() || j.value("format", std::string()) != "gimbal-ident/1") {
                  error(fmt::format("{}: format: expected \"gimbal-ident/1\" (gimbal-ctl identify's output)",
                                    ident_path));
                  return cli::kRuntimeFailure;
                }
                for (int i = 0; i < 2; ++i) {
                  std::string why;
                  bool bad = false;
                  auto c = from_ident(j, ident_path, i == 0 ? 'x' : 'y', sheet, why, bad);
                  if (bad) {
                    error(why);
                    return cli::kRuntimeFailure;
                  }
                  if (!why.empty()) info(g, why);
                  if (c) cap[static_cast<std::size_t>(i)] = *c;
                }
              }
              const auto issues = gimbal::check_profile(*profile, cap[0], cap[1]);
              for (const auto& is : issues)
                std::cout << fmt::format("{}:{}: servo {}, {} {}: {}\n", path, is.line, is.axis,
                                         profile->kind == gimbal::ProfileKind::periodic ? "row" : "sample", is.row,
                                         is.what);
              if (!issues.empty()) {
                error(fmt::format("{}: {} {}: the servos cannot follow the profile as written", path, issues.size(),
                                  issues.size() == 1 ? "problem" : "problems"));
                return cli::kRuntimeFailure;
              }
              std::cout << fmt::format("{}: the servos can follow every row\n", path);
              return cli::kOk;
            }
            MotionJob job;
            job.what = fmt::format("profile {} ({}, {} rows)", path, gimbal::to_string(profile->kind), rows);
            job.profile_meta = std::filesystem::path(path).filename().string();
            job.total_s = traj->duration_s();
            job.source = [traj](const gimbal::TickInfo& t) -> std::optional<gimbal::GimbalCommand> {
              auto sp = traj->at(t.tick);
              if (!sp) return std::nullopt;
              return sp->command;
            };
            const int repeats = profile->repeat;
            job.row_text = [traj, rows, repeats](std::int64_t tick) {
              auto sp = traj->at(tick);
              if (!sp) return std::string();
              return fmt::format("row {}/{}{}{}", sp->row, rows, sp->line ? fmt::format(" (line {})", sp->line) : "",
                                 repeats > 1 ? fmt::format(", pass {}/{}", sp->pass, repeats) : "");
            };
            return run_motion(g, *s, rec, job);
          }};
}

}  // namespace gimbal_ctl

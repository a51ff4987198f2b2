// Parser of docs/spec/control-files.md and the trajectory generator. Written to be
// safe on any input bytes (a fuzz target feeds it garbage): no recursion, no
// unchecked indexing, every number through std::from_chars.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <gimbal/profile.hpp>

namespace gimbal {

using imucal::Errc;

std::string_view to_string(ProfileKind k) noexcept {
  switch (k) {
    case ProfileKind::periodic: return "PERIODIC";
    case ProfileKind::seq_angle: return "SEQ_ANGLE";
    case ProfileKind::seq_rate: return "SEQ_RATE";
  }
  return "?";
}

std::optional<ProfileKind> parse_profile_kind(std::string_view s) noexcept {
  for (auto k : {ProfileKind::periodic, ProfileKind::seq_angle, ProfileKind::seq_rate})
    if (s == to_string(k)) return k;
  return std::nullopt;
}

double Profile::duration_s() const noexcept {
  if (kind == ProfileKind::periodic) {
    double one = 0;
    for (const auto& r : rows) one += r.duration_s;
    return one * repeat;
  }
  return rate_hz > 0 ? static_cast<double>(samples.size()) / rate_hz : 0.0;
}

std::optional<std::string> ProfileParseOptions::validate() const {
  if (auto e = limits.validate()) return e;
  if (!(max_rate_hz > 0) || !std::isfinite(max_rate_hz)) return "max_rate_hz must be finite and > 0";
  return std::nullopt;
}

namespace {

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

// Characters a text editor does not show, named in messages so that a refusal of
// "PERIODIC" can be understood: a byte-order mark, no-break and zero-width spaces.
struct Invisible {
  std::string_view utf8;
  std::string_view name;
};
constexpr Invisible kInvisible[] = {
    {"\xEF\xBB\xBF", "U+FEFF"}, {"\xC2\xA0", "U+00A0"}, {"\xE2\x80\x8B", "U+200B"},
    {"\xE2\x80\xAF", "U+202F"}, {"\xE2\x80\x8C", "U+200C"}, {"\xE2\x80\x8D", "U+200D"},
};

// " (the line holds a <U+00A0>, which does not separate fields)" when it does; else "".
std::string invisible_hint(std::string_view line) {
  for (const auto& inv : kInvisible)
    if (line.find(inv.utf8) != std::string_view::npos)
      return fmt::format(" (the line holds a <{}>, which does not separate fields)", inv.name);
  return {};
}

std::string quoted(std::string_view s) {
  constexpr std::size_t kMax = 40;
  const std::string_view head = s.substr(0, kMax);
  std::string out = "\"";
  for (std::size_t i = 0; i < head.size();) {
    bool named = false;
    for (const auto& inv : kInvisible)
      if (head.substr(i).starts_with(inv.utf8)) {
        out += fmt::format("<{}>", inv.name);
        i += inv.utf8.size();
        named = true;
        break;
      }
    if (named) continue;
    const auto c = static_cast<unsigned char>(head[i++]);
    out += c < 0x20 || c == 0x7F ? fmt::format("<U+{:04X}>", c) : std::string(1, static_cast<char>(c));
  }
  if (s.size() > kMax) out += "...";
  return out + "\"";
}

std::optional<double> to_number(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

std::optional<long long> to_integer(std::string_view s) {
  long long v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

class Parser {
 public:
  Parser(std::string_view name, const ProfileParseOptions& o) : name_(name), o_(o) {}

  imucal::Result<Profile> run(std::string_view text) {
    Profile p;
    p.name = std::string(name_);
    bool have_id = false, have_setting = false;
    std::size_t id_line = 0;
    std::size_t expected_index = 1;
    std::size_t line_no = 0;
    // A byte-order mark from an editor that saves "UTF-8 with BOM" is not content.
    std::size_t pos = text.starts_with("\xEF\xBB\xBF") ? 3 : 0;
    while (pos <= text.size()) {
      const std::size_t nl = text.find('\n', pos);
      std::string_view line = text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
      pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
      ++line_no;
      if (const auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      const auto f = split_fields(line);
      if (f.empty()) continue;
      line_ = line_no;
      if (!have_id) {
        const auto kind = parse_profile_kind(f[0]);
        if (!kind)
          return err(fmt::format("wrong kind of file: the first line must be the ID PERIODIC, SEQ_ANGLE or "
                                 "SEQ_RATE, got {}",
                                 quoted(f[0])));
        if (f.size() != 1) return err(fmt::format("the ID line holds only the ID, got {} fields", f.size()));
        p.kind = *kind;
        have_id = true;
        id_line = line_no;
        continue;
      }
      if (f[0] == "repeat" || f[0] == "rate_hz") {
        const bool periodic = p.kind == ProfileKind::periodic;
        if (f[0] == "repeat" && !periodic) return err("repeat is only for PERIODIC files");
        if (f[0] == "rate_hz" && periodic) return err("rate_hz is only for SEQ_ANGLE and SEQ_RATE files");
        if (have_setting) return err(fmt::format("a second {} line", f[0]));
        if (expected_index != 1) return err(fmt::format("{} must come right after the ID, before the rows", f[0]));
        if (f.size() != 2) return err(fmt::format("{} takes one value, got {}", f[0], f.size() - 1));
        have_setting = true;
        if (periodic) {
          const auto n = to_integer(f[1]);
          if (!n || *n < 1 || *n > 1'000'000)
            return err(fmt::format("repeat: expected an integer from 1 to 1000000, got {}", quoted(f[1])));
          p.repeat = static_cast<int>(*n);
        } else {
          const auto r = to_number(f[1]);
          if (!r || !std::isfinite(*r) || !(*r > 0) || *r > o_.max_rate_hz)
            return err(fmt::format("rate_hz: expected a number in (0, {:g}], got {}", o_.max_rate_hz, quoted(f[1])));
          p.rate_hz = *r;
        }
        continue;
      }
      // A data row.
      const bool periodic = p.kind == ProfileKind::periodic;
      const std::size_t want = periodic ? 6 : 3;
      if (f.size() != want)
        return err(fmt::format("expected {} fields ({}), got {}", want,
                               periodic ? "index x_mode x_value y_mode y_value time_s"
                                        : (p.kind == ProfileKind::seq_angle ? "index x_angle_deg y_angle_deg"
                                                                            : "index x_rate_dps y_rate_dps"),
                               f.size()) +
                   invisible_hint(line));
      const auto index = to_integer(f[0]);
      if (!index) return err(fmt::format("index: expected an integer, got {}", quoted(f[0])));
      if (*index != static_cast<long long>(expected_index))
        return err(fmt::format("index: expected {} (indices start at 1 and increase by 1), got {}", expected_index,
                               *index));
      ++expected_index;
      if (periodic) {
        PeriodicRow row;
        row.line = line_no;
        auto x = command(f[1], f[2], "x");
        if (!x) return std::unexpected(x.error());
        auto y = command(f[3], f[4], "y");
        if (!y) return std::unexpected(y.error());
        row.command = {*x, *y};
        const auto t = to_number(f[5]);
        if (!t) return err(fmt::format("time_s: expected a number, got {}", quoted(f[5])));
        if (!std::isfinite(*t) || !(*t > 0)) return err(fmt::format("time_s: must be finite and > 0, got {}", f[5]));
        row.duration_s = *t;
        p.rows.push_back(row);
      } else {
        const bool angle = p.kind == ProfileKind::seq_angle;
        std::array<double, 2> v{};
        for (int a = 0; a < 2; ++a) {
          const char* field = angle ? (a == 0 ? "x_angle_deg" : "y_angle_deg") : (a == 0 ? "x_rate_dps" : "y_rate_dps");
          const auto n = to_number(f[1 + a]);
          if (!n) return err(fmt::format("{}: expected a number, got {}", field, quoted(f[1 + a])));
          if (!std::isfinite(*n)) return err(fmt::format("{}: must be finite, got {}", field, f[1 + a]));
          const ServoCommand c = angle ? ServoCommand::angle(*n * kDegToRad) : ServoCommand::rate(*n * kDegToRad);
          if (auto ok = check_command(c, o_.limits, field); !ok) return err(ok.error().message);
          v[a] = c.value;
        }
        p.samples.push_back(v);
        p.sample_lines.push_back(line_no);
      }
    }
    if (!have_id) {
      line_ = 0;
      return err("empty file: no ID line (PERIODIC, SEQ_ANGLE or SEQ_RATE)");
    }
    if ((p.kind == ProfileKind::periodic ? p.rows.size() : p.samples.size()) == 0) {
      line_ = id_line;
      return err("no data rows after the ID");
    }
    if (p.kind == ProfileKind::seq_angle) {
      // Each row is one tick: the step between rows implies a rate the servo must follow.
      for (std::size_t i = 1; i < p.samples.size(); ++i)
        for (int a = 0; a < 2; ++a) {
          double d = std::remainder(p.samples[i][a] - p.samples[i - 1][a], 2.0 * std::numbers::pi);
          const double rate = std::abs(d) * p.rate_hz;
          if (rate > o_.limits.rate_limit_rad_s() * (1 + 1e-9)) {
            line_ = p.sample_lines[i];
            return err(fmt::format("{}: the step from the previous row means {:g} deg/s at {:g} Hz, over the limit "
                                   "of {:g} deg/s",
                                   a == 0 ? "x_angle_deg" : "y_angle_deg", rate * kRadToDeg, p.rate_hz,
                                   o_.limits.rate_limit_rad_s() * kRadToDeg));
          }
        }
    }
    return p;
  }

 private:
  imucal::Result<ServoCommand> command(std::string_view mode_text, std::string_view value_text, std::string_view axis) {
    const std::string mfield = fmt::format("{}_mode", axis), vfield = fmt::format("{}_value", axis);
    ControlMode mode;
    if (mode_text == "rate") mode = ControlMode::rate;
    else if (mode_text == "angle") mode = ControlMode::angle;
    else if (mode_text == "none") mode = ControlMode::none;
    else return err(fmt::format("{}: expected rate, angle or none, got {}", mfield, quoted(mode_text)));
    if (mode == ControlMode::none) {
      if (value_text != "-") return err(fmt::format("{}: mode none takes \"-\", got {}", vfield, quoted(value_text)));
      return ServoCommand::none();
    }
    if (value_text == "-") return err(fmt::format("{}: \"-\" is only allowed with mode none", vfield));
    const auto v = to_number(value_text);
    if (!v) return err(fmt::format("{}: expected a number, got {}", vfield, quoted(value_text)));
    if (!std::isfinite(*v)) return err(fmt::format("{}: must be finite, got {}", vfield, value_text));
    const ServoCommand c{mode, *v * kDegToRad};
    if (auto ok = check_command(c, o_.limits, vfield); !ok) return err(ok.error().message);
    return c;
  }

  std::unexpected<imucal::Error> err(std::string message) const {
    return imucal::fail(Errc::parse_error, std::move(message), std::string(name_), line_);
  }

  std::string_view name_;
  const ProfileParseOptions& o_;
  std::size_t line_ = 0;
};

}  // namespace

imucal::Result<Profile> parse_profile(std::string_view text, std::string_view name, const ProfileParseOptions& options) {
  if (auto e = options.validate()) throw std::invalid_argument("ProfileParseOptions: " + *e);
  return Parser(name, options).run(text);
}

imucal::Result<Profile> read_profile(const std::filesystem::path& path, const ProfileParseOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return imucal::fail(Errc::io_error, "cannot open the profile file", path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return imucal::fail(Errc::io_error, "cannot read the profile file", path.string());
  return parse_profile(ss.str(), path.string(), options);
}

// ---- chirp ----

std::optional<std::string> ChirpOptions::validate() const {
  if (auto e = limits.validate()) return e;
  if (!drive_x && !drive_y) return "the chirp drives no servo";
  if (mode != ControlMode::angle && mode != ControlMode::rate) return "the chirp mode must be angle or rate";
  if (!std::isfinite(min_value) || !std::isfinite(max_value)) return "min and max must be finite";
  if (!(min_value < max_value)) return "min must be below max";
  for (double v : {min_value, max_value})
    if (auto ok = check_command(ServoCommand{mode, v}, limits, "chirp"); !ok) return ok.error().message;
  if (!(period_end_s > 0) || !std::isfinite(period_start_s) || !(period_start_s >= period_end_s))
    return "periods must be > 0 with the longest (start) ≥ the shortest (end)";
  if (!(duration_s > 0) || !std::isfinite(duration_s)) return "duration must be finite and > 0";
  if (duration_s / period_end_s > 1e6) return "duration / shortest period is over 1e6 periods";
  if (repeats < 1 || repeats > 10000) return "repeats must be from 1 to 10000";
  return std::nullopt;
}

Profile make_chirp(const ChirpOptions& o) {
  if (auto e = o.validate()) throw std::invalid_argument("ChirpOptions: " + *e);
  Profile p;
  p.kind = ProfileKind::periodic;
  p.name = "chirp";
  p.repeat = o.repeats;
  auto row = [&](double value, double dt) {
    const ServoCommand c{o.mode, value};
    p.rows.push_back({GimbalCommand{o.drive_x ? c : ServoCommand::none(), o.drive_y ? c : ServoCommand::none()}, dt, 0});
  };
  // Period falls linearly with the time into the wave (the 2 s settling time excluded).
  double t = 0;
  bool first = true;
  while (t < o.duration_s - 1e-12) {
    const double period = o.period_start_s + (o.period_end_s - o.period_start_s) * (t / o.duration_s);
    const double low = std::min(period / 2, o.duration_s - t);
    row(o.min_value, low + (first ? kChirpSettleExtraS : 0.0));
    t += low;
    first = false;
    if (t >= o.duration_s - 1e-12) break;
    const double high = std::min(period / 2, o.duration_s - t);
    row(o.max_value, high);
    t += high;
  }
  return p;
}

// ---- trajectory ----

Trajectory::Trajectory(Profile profile, double tick_rate_hz) : profile_(std::move(profile)), tick_rate_hz_(tick_rate_hz) {
  if (!(tick_rate_hz_ > 0) || !std::isfinite(tick_rate_hz_)) throw std::invalid_argument("Trajectory: tick rate must be > 0");
  if (profile_.kind == ProfileKind::periodic) {
    if (profile_.rows.empty() || profile_.repeat < 1) throw std::invalid_argument("Trajectory: empty profile");
    std::int64_t end = 0;
    for (const auto& r : profile_.rows) {
      end += std::max<std::int64_t>(1, std::llround(r.duration_s * tick_rate_hz_));
      row_end_tick_.push_back(end);
    }
    pass_ticks_ = end;
    total_ticks_ = end * profile_.repeat;
  } else {
    if (profile_.samples.empty() || !(profile_.rate_hz > 0)) throw std::invalid_argument("Trajectory: empty profile");
    total_ticks_ = static_cast<std::int64_t>(
        std::ceil(static_cast<double>(profile_.samples.size()) * tick_rate_hz_ / profile_.rate_hz - 1e-9));
    pass_ticks_ = total_ticks_;
  }
}

std::optional<Setpoint> Trajectory::at(std::int64_t tick) const {
  if (tick < 0 || tick >= total_ticks_) return std::nullopt;
  Setpoint s;
  if (profile_.kind == ProfileKind::periodic) {
    s.pass = static_cast<int>(tick / pass_ticks_) + 1;
    const std::int64_t in_pass = tick % pass_ticks_;
    const auto it = std::upper_bound(row_end_tick_.begin(), row_end_tick_.end(), in_pass);
    const auto i = static_cast<std::size_t>(it - row_end_tick_.begin());
    const auto& row = profile_.rows[std::min(i, profile_.rows.size() - 1)];
    s.command = row.command;
    s.row = i + 1;
    s.line = row.line;
    return s;
  }
  auto i = static_cast<std::size_t>(std::floor((static_cast<double>(tick) + 1e-9) * profile_.rate_hz / tick_rate_hz_));
  i = std::min(i, profile_.samples.size() - 1);
  const auto& v = profile_.samples[i];
  if (profile_.kind == ProfileKind::seq_angle)
    s.command = {ServoCommand::angle(v[0]), ServoCommand::angle(v[1])};
  else
    s.command = {ServoCommand::rate(v[0]), ServoCommand::rate(v[1])};
  s.row = i + 1;
  s.line = i < profile_.sample_lines.size() ? profile_.sample_lines[i] : 0;
  return s;
}

}  // namespace gimbal

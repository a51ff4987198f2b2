#pragma once
// gimbal-ctl's subcommands, one per <name>_cmd.cpp, and what they share: the
// settings (defaults < config file < GIMBAL_DEVICE < flags), opening a device as a
// Session (the in-process virtual gimbal for `sim`), and the recorded motion run
// that manual, run and chirp have in common.

#include <CLI/CLI.hpp>
#include <cmath>
#include <filesystem>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/control.hpp>
#include <gimbal/live_feed.hpp>
#include <gimbal/profile.hpp>
#include <gimbal/recorder.hpp>
#include <gimbal/session.hpp>

namespace gimbal_ctl {

// Exit code when the link was lost (after the servos were told to stop).
inline constexpr int kExitLinkLost = 4;
// Exit code when the device faulted (the gateway reset, a servo stopped answering)
// and motion could no longer be trusted (after the servos were told to stop).
inline constexpr int kExitDeviceFault = 5;
// Exit code of `stop` when the servos still move afterwards, and of `status` when
// they move while no controller sends references.
inline constexpr int kExitMoving = 6;
// A servo whose measured rate averages below this over the window is at rest
// (docs/gimbal-ctl.md, "Safety model"): 30x the mean's noise (0.3 deg/s rms over
// ~60 samples), far below any commanded motion.
inline constexpr double kRestRateDegS = 1.0;

struct Globals {
  std::string device;        // --device (empty: GIMBAL_DEVICE, then the config file)
  std::string config_path;   // --config (empty: the default path)
  std::string zero_file;     // --zero-file (empty: config, then the default path); "none": no zero
  std::string telemetry = "auto";
  double max_rate_deg_s = 360.0;
  double link_lost_ms = 100.0;
  std::string sim_config;    // --sim-config for `sim`
  std::string sim_faults;    // --sim-faults SPEC for `sim` (gimbal/fault_injection.hpp)
  std::string sim_truth_out;  // --sim-truth-out FILE: the `sim` gimbal's truth, as gimbal-sim --truth-out
  bool reconnect = false;    // --reconnect: after a lost link or a device fault, reconnect and record on
  double reconnect_timeout_s = 10.0;
  int max_reconnects = 10;
  int rt_priority = 20;      // --rt-priority: SCHED_FIFO for the 250 Hz loop (0: off)
  int reference_timeout_ms = 250;  // --reference-timeout-ms: the gateway's watchdog (0: off)
  bool quiet = false;
  int verbose = 0;
};

struct Settings {
  std::string device;         // the URI text
  std::string device_source;  // "--device", "GIMBAL_DEVICE", "config file …"
  std::filesystem::path zero_file;  // empty: none
  gimbal::ZeroOffsets zero;
  gimbal::ControlLimits limits;
  std::filesystem::path log_dir = "logs";
  std::string imu;            // config `imu` → log metadata
};

// Resolves the settings; prints the problem and returns nullopt on failure
// (`need_device`: a missing device is an error).
std::optional<Settings> resolve_settings(const Globals& g, bool need_device, int& exit_code);

// An open gateway: the Session, and the virtual gimbal behind it for `sim`.
class Connection {
 public:
  Connection();
  ~Connection();
  Connection(Connection&&) noexcept;
  Connection& operator=(Connection&&) noexcept;
  gimbal::Session& session() { return *session_; }
  std::string description;  // for messages and log metadata

  // Closes the session and opens a new one to the same device, retrying until
  // `timeout_s` (the device node may come back later: a USB re-plug). After a
  // device fault the link is alive and the gateway is asked again at once; after a
  // lost link the in-process sim comes back only when its cable is plugged back.
  // Prints nothing; the error says why the last attempt failed.
  gimbal::Result<void> reconnect(bool after_device_fault, double timeout_s, const std::atomic<int>& cancel);

  std::unique_ptr<gimbal::Session> session_;
  std::string uri_text;
  gimbal::SessionOptions session_options;
  struct Sim;
  std::unique_ptr<Sim> sim_;
};

// Prints what went wrong and returns nullopt on failure. A `watch_only`
// connection (status, monitor) leaves the gateway's watchdog setting alone.
std::optional<Connection> open_connection(const Globals& g, const Settings& s, bool watch_only = false);

// Mean and largest |rate| per servo over some telemetry samples.
struct AxisMotion {
  double mean_rate_deg_s = 0.0;
  double max_abs_rate_deg_s = 0.0;
  std::size_t samples = 0;
};
struct MotionSeen {
  AxisMotion x, y;
  bool at_rest() const {
    return x.samples > 0 && y.samples > 0 && std::abs(x.mean_rate_deg_s) < kRestRateDegS &&
           std::abs(y.mean_rate_deg_s) < kRestRateDegS;
  }
};
MotionSeen motion_of(const std::vector<gimbal::TelemetrySample>& samples);
// "x +40.0 deg/s, y -140.0 deg/s"
std::string rates_text(const MotionSeen& m);

// How the watching commands (status, monitor) begin: resolve the settings (a device
// is needed), open it and start its receiver. Prints what went wrong and returns
// nullopt, with the exit code in `exit_code`, on failure.
std::optional<Connection> open_receiving(const Globals& g, int& exit_code);

// Diagnostics on stderr, honouring -q / -v.
void info(const Globals& g, const std::string& text);
void debug(const Globals& g, const std::string& text);
void error(const std::string& text);

// Recording flags of manual, run and chirp.
struct RecordFlags {
  std::string log;       // --log FILE.csv ("" with the flag: dated name)
  bool log_given = false;
  bool no_log = false;
  std::string matlab;    // --matlab FILE.m ("" with the flag: beside the CSV)
  bool matlab_given = false;
  bool force = false;    // --force: replace existing files
  bool no_live_feed = false;  // --no-live-feed: publish nothing for `monitor --attach`
  std::string note;
  std::string calibrated;  // --calibrated GYRO,ACCEL: the IMU's calibrated output into the log
  bool calibrated_given = false;
};
void add_record_flags(CLI::App& app, RecordFlags& f);

struct MotionJob {
  std::string what;                 // "manual", "profile calibration.txt", "chirp"
  std::string profile_meta;         // log metadata `profile`
  gimbal::CommandSource source;     // nullopt ends
  double total_s = 0;               // 0: open-ended (manual without --time)
  std::function<std::string(std::int64_t tick)> row_text;  // "row 3/12 (line 14)" for progress
  bool limit_is_time = false;       // reaching the source's end means the --time limit
};

// The live feed of a motion job on this connection (`monitor --attach` reads it);
// nullptr, after a note on stderr, when it cannot be opened: the job runs without it.
std::unique_ptr<gimbal::LiveFeed> open_live_feed(const Globals& g, const Settings& s, Connection& c,
                                                 const MotionJob& job);

// Connects, records, streams the job at 250 Hz, stops safely; prints the summary.
// Returns the exit code (0, 1, kExitLinkLost, 128+N).
int run_motion(const Globals& g, const Settings& s, const RecordFlags& rec, const MotionJob& job);

struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

Command add_list_command(CLI::App& parent, Globals& g);
Command add_status_command(CLI::App& parent, Globals& g);
Command add_send_command(CLI::App& parent, Globals& g);
Command add_zero_command(CLI::App& parent, Globals& g);
Command add_manual_command(CLI::App& parent, Globals& g);
Command add_run_command(CLI::App& parent, Globals& g);
Command add_chirp_command(CLI::App& parent, Globals& g);
Command add_monitor_command(CLI::App& parent, Globals& g);
Command add_stop_command(CLI::App& parent, Globals& g);
Command add_upload_command(CLI::App& parent, Globals& g);
Command add_identify_command(CLI::App& parent, Globals& g);

}  // namespace gimbal_ctl

#include <gimbal/live_feed.hpp>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include <fmt/format.h>
#include <gimbal/device_uri.hpp>

namespace gimbal {

namespace {

constexpr std::uint32_t kMagic = 0x31464c47;  // "GLF1"
enum class Type : std::uint8_t { hello = 1, samples = 2, status = 3 };
constexpr std::size_t kMaxDatagram = 1 << 16;

std::string errno_text() { return std::strerror(errno); }

// Abstract address: sun_path[0] = 0, then the name (not NUL-terminated).
Result<std::pair<sockaddr_un, socklen_t>> address(const std::string& name) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (name.empty() || name.size() + 1 > sizeof a.sun_path)
    return imucal::fail(Errc::invalid_data, fmt::format("live feed name of {} bytes (1 to {})", name.size(),
                                                        sizeof a.sun_path - 1));
  std::memcpy(a.sun_path + 1, name.data(), name.size());
  return std::pair{a, static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size())};
}

class Writer {
 public:
  template <class T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    out.insert(out.end(), p, p + sizeof(T));
  }
  void put(std::string_view s) {
    put(static_cast<std::uint32_t>(s.size()));
    out.insert(out.end(), s.begin(), s.end());
  }
  std::vector<std::uint8_t> out;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> d) : d_(d) {}
  template <class T>
  bool get(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (d_.size() - pos_ < sizeof(T)) return false;
    std::memcpy(&v, d_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool get(std::string& s) {
    std::uint32_t n = 0;
    if (!get(n) || d_.size() - pos_ < n) return false;
    s.assign(reinterpret_cast<const char*>(d_.data() + pos_), n);
    pos_ += n;
    return true;
  }
  bool done() const { return pos_ == d_.size(); }
  std::size_t left() const { return d_.size() - pos_; }

 private:
  std::span<const std::uint8_t> d_;
  std::size_t pos_ = 0;
};

void put_servo(Writer& w, const ServoSampleSi& s) {
  w.put(static_cast<std::uint8_t>(s.valid));
  w.put(static_cast<std::uint8_t>(s.mode));
  w.put(s.sample_seq);
  for (double v : {s.t_device_s, s.angle_ref_rad, s.rate_ref_rad_s, s.angle_meas_rad, s.rate_meas_rad_s, s.current_a,
                   s.pwm_duty, s.detail_age_s})
    w.put(v);
}

bool get_servo(Reader& r, ServoSampleSi& s) {
  std::uint8_t valid = 0, mode = 0;
  if (!r.get(valid) || !r.get(mode) || !r.get(s.sample_seq) || valid > 1 || mode > 3) return false;
  s.valid = valid != 0;
  s.mode = static_cast<ControlMode>(mode);
  for (double* v : {&s.t_device_s, &s.angle_ref_rad, &s.rate_ref_rad_s, &s.angle_meas_rad, &s.rate_meas_rad_s,
                    &s.current_a, &s.pwm_duty, &s.detail_age_s})
    if (!r.get(*v)) return false;
  return true;
}

void put_sample(Writer& w, const TelemetrySample& s) {
  w.put(s.t_device_s);
  put_servo(w, s.x);
  put_servo(w, s.y);
  const ImuSampleSi& m = s.imu;
  w.put(static_cast<std::uint8_t>(m.valid));
  w.put(static_cast<std::uint8_t>(m.fresh));
  w.put(m.data_index);
  w.put(m.t_device_s);
  for (const Vec3Lsb* v : {&m.gyr1_lsb, &m.gyr2_lsb, &m.acc1_lsb, &m.acc2_lsb, &m.comp_lsb}) w.put(*v);
  for (double v : {m.temp_l3g4200d_c, m.temp_mpu6050_c, m.abs_p_temp_c, m.diff_p_temp_c, m.abs_p_pa, m.diff_p_pa,
                   m.sent_data_set_num})
    w.put(v);
}

bool get_sample(Reader& r, TelemetrySample& s) {
  if (!r.get(s.t_device_s) || !get_servo(r, s.x) || !get_servo(r, s.y)) return false;
  ImuSampleSi& m = s.imu;
  std::uint8_t valid = 0, fresh = 0;
  if (!r.get(valid) || !r.get(fresh) || !r.get(m.data_index) || !r.get(m.t_device_s) || valid > 1 || fresh > 1)
    return false;
  m.valid = valid != 0;
  m.fresh = fresh != 0;
  for (Vec3Lsb* v : {&m.gyr1_lsb, &m.gyr2_lsb, &m.acc1_lsb, &m.acc2_lsb, &m.comp_lsb})
    if (!r.get(*v)) return false;
  for (double* v : {&m.temp_l3g4200d_c, &m.temp_mpu6050_c, &m.abs_p_temp_c, &m.diff_p_temp_c, &m.abs_p_pa,
                    &m.diff_p_pa, &m.sent_data_set_num})
    if (!r.get(*v)) return false;
  return true;
}

std::size_t encoded_sample_bytes() {
  Writer w;
  put_sample(w, TelemetrySample{});
  return w.out.size();
}

void put_header(Writer& w, Type t) {
  w.put(kMagic);
  w.put(static_cast<std::uint8_t>(t));
}

std::vector<std::uint8_t> encode_samples(std::uint64_t first_seq, std::span<const TelemetrySample> s) {
  Writer w;
  w.out.reserve(16 + s.size() * encoded_sample_bytes());
  put_header(w, Type::samples);
  w.put(first_seq);
  w.put(static_cast<std::uint32_t>(s.size()));
  for (const auto& x : s) put_sample(w, x);
  return std::move(w.out);
}

std::unexpected<Error> bad_message(std::string_view why) {
  return imucal::fail(Errc::parse_error, fmt::format("live feed: bad message: {}", why));
}

}  // namespace

Result<std::string> live_feed_name(std::string_view device, int sim_pid) {
  auto uri = parse_device_uri(device);
  if (!uri) return std::unexpected(uri.error());
  std::string key;
  switch (uri->kind) {
    case DeviceKind::serial: {
      // Any spelling of the tty (a symlink such as gimbal-sim --link) names one feed.
      std::error_code ec;
      const auto real = std::filesystem::canonical(uri->target, ec);
      key = "serial:" + (ec ? uri->target : real.string());
      break;
    }
    case DeviceKind::sim:
      key = sim_pid > 0 ? fmt::format("sim:{}", sim_pid) : std::string("sim");
      break;
    default:
      key = fmt::format("{}:{}", to_string(uri->kind), uri->target);
      break;
  }
  std::string name = std::string(kLiveFeedPrefix) + key;
  if (auto a = address(name); !a) return std::unexpected(a.error());
  return name;
}

std::vector<std::string> list_live_feeds() {
  // Num RefCount Protocol Flags Type St Inode Path; listening sockets carry
  // __SO_ACCEPTCON (0x10000) in Flags, abstract paths start with '@'.
  std::vector<std::string> out;
  std::ifstream in("/proc/net/unix");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    const auto at = line.find(" @");
    if (at == std::string::npos) continue;
    const std::string path = line.substr(at + 2);
    if (!path.starts_with(kLiveFeedPrefix)) continue;
    unsigned num = 0, ref = 0, proto = 0, flags = 0;
    if (std::sscanf(line.c_str(), "%x: %x %x %x", &num, &ref, &proto, &flags) != 4 || !(flags & 0x10000)) continue;
    if (std::find(out.begin(), out.end(), path) == out.end()) out.push_back(path);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::uint8_t> encode_live_message(const LiveMessage& m) {
  Writer w;
  if (const auto* h = std::get_if<LiveHello>(&m)) {
    put_header(w, Type::hello);
    w.put(std::string_view(h->device));
    w.put(std::string_view(h->job));
    w.put(static_cast<std::uint8_t>(h->telemetry));
    w.put(h->rate_hz);
    w.put(h->pid);
  } else if (const auto* s = std::get_if<LiveSamples>(&m)) {
    return encode_samples(s->first_seq, s->samples);
  } else {
    const auto& st = std::get<LiveStatus>(m);
    put_header(w, Type::status);
    w.put(st.job_t_s);
    w.put(static_cast<std::uint8_t>(st.link_up));
    w.put(st.frames_per_s);
    for (std::uint64_t v : {st.corrupt, st.dropped, st.samples_published, st.missed_messages, st.missed_samples})
      w.put(v);
  }
  return std::move(w.out);
}

Result<LiveMessage> decode_live_message(std::span<const std::uint8_t> datagram) {
  Reader r(datagram);
  std::uint32_t magic = 0;
  std::uint8_t type = 0;
  if (!r.get(magic) || magic != kMagic) return bad_message("not a gimbal-imucal live feed message of version 1");
  if (!r.get(type)) return bad_message("no type");
  switch (static_cast<Type>(type)) {
    case Type::hello: {
      LiveHello h;
      std::uint8_t mode = 0;
      if (!r.get(h.device) || !r.get(h.job) || !r.get(mode) || !r.get(h.rate_hz) || !r.get(h.pid) || mode > 2 ||
          !r.done())
        return bad_message("hello of the wrong size");
      h.telemetry = static_cast<TelemetryMode>(mode);
      return h;
    }
    case Type::samples: {
      LiveSamples s;
      std::uint32_t n = 0;
      if (!r.get(s.first_seq) || !r.get(n)) return bad_message("samples without a count");
      if (static_cast<std::uint64_t>(n) * encoded_sample_bytes() != r.left())
        return bad_message(fmt::format("{} samples in {} bytes", n, r.left()));
      s.samples.resize(n);
      for (auto& x : s.samples)
        if (!get_sample(r, x)) return bad_message("a sample field out of range");
      return s;
    }
    case Type::status: {
      LiveStatus st;
      std::uint8_t up = 0;
      if (!r.get(st.job_t_s) || !r.get(up) || !r.get(st.frames_per_s) || !r.get(st.corrupt) || !r.get(st.dropped) ||
          !r.get(st.samples_published) || !r.get(st.missed_messages) || !r.get(st.missed_samples) || up > 1 ||
          !r.done())
        return bad_message("status of the wrong size");
      st.link_up = up != 0;
      return st;
    }
  }
  return bad_message(fmt::format("unknown type {}", type));
}

// --- publisher -------------------------------------------------------------------

struct LiveFeed::Impl {
  struct Client {
    int fd = -1;
    std::uint64_t missed_messages = 0, missed_samples = 0;
  };
  LiveFeedOptions o;
  int listen_fd = -1;
  mutable std::mutex m;  // clients and stats: publish() on one thread, stats() from any
  std::vector<Client> clients;
  LiveFeedStats st;
  std::uint64_t seq = 0;
  double t0 = NAN, last_t = NAN;
  std::chrono::steady_clock::time_point last_status{};
  std::thread th;
  std::atomic<bool> stop{false};

  ~Impl() {
    for (auto& c : clients) ::close(c.fd);
    if (listen_fd >= 0) ::close(listen_fd);
  }

  // With `m` held. A message goes whole or not at all (SEQPACKET); a full buffer
  // costs that reader this message, a gone reader its place.
  bool send_to(Client& c, const std::vector<std::uint8_t>& bytes, std::uint64_t samples) {
    for (;;) {
      const ssize_t n = ::send(c.fd, bytes.data(), bytes.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n >= 0) return true;
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) {
        ++c.missed_messages;
        c.missed_samples += samples;
        ++st.missed_messages;
        return true;
      }
      return false;
    }
  }

  void drop_closed(std::vector<bool>& gone) {
    std::size_t k = 0;
    for (std::size_t i = 0; i < clients.size(); ++i) {
      if (gone[i]) ::close(clients[i].fd);
      else clients[k++] = clients[i];
    }
    clients.resize(k);
    st.readers_now = clients.size();
  }

  void accept_waiting() {
    for (;;) {
      const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno == EINTR || errno == ECONNABORTED) continue;
        return;  // EAGAIN: nobody waiting (other errors: try again next time)
      }
      ucred cred{};
      socklen_t len = sizeof cred;
      const bool same_user = ::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0 &&
                             (cred.uid == ::geteuid() || cred.uid == 0);
      if (!same_user || clients.size() >= o.max_readers) {
        ::close(fd);
        ++st.readers_refused;
        continue;
      }
      (void)::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &o.send_buffer_bytes, sizeof o.send_buffer_bytes);
      Client c{fd};
      if (!send_to(c, encode_live_message(o.hello), 0)) {
        ::close(fd);
        continue;
      }
      clients.push_back(c);
      ++st.readers_total;
      st.readers_now = clients.size();
    }
  }
};

LiveFeed::LiveFeed(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LiveFeed::~LiveFeed() { stop(); }

Result<std::unique_ptr<LiveFeed>> LiveFeed::open(const LiveFeedOptions& options) {
  auto a = address(options.name);
  if (!a) return std::unexpected(a.error());
  auto impl = std::make_unique<Impl>();
  impl->o = options;
  if (impl->o.max_samples_per_message == 0) impl->o.max_samples_per_message = 1;
  impl->o.max_samples_per_message =
      std::min(impl->o.max_samples_per_message, (kMaxDatagram - 64) / encoded_sample_bytes());
  impl->listen_fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (impl->listen_fd < 0) return imucal::fail(Errc::io_error, "live feed: socket: " + errno_text());
  if (::bind(impl->listen_fd, reinterpret_cast<const sockaddr*>(&a->first), a->second) != 0) {
    const int e = errno;
    return imucal::fail(e == EADDRINUSE ? Errc::busy : Errc::io_error,
                        fmt::format("live feed @{}: {}", options.name,
                                    e == EADDRINUSE ? std::string("another process publishes it") : std::strerror(e)));
  }
  if (::listen(impl->listen_fd, 16) != 0)
    return imucal::fail(Errc::io_error, fmt::format("live feed @{}: listen: {}", options.name, errno_text()));
  return std::unique_ptr<LiveFeed>(new LiveFeed(std::move(impl)));
}

const std::string& LiveFeed::name() const noexcept { return impl_->o.name; }

void LiveFeed::publish(std::span<const TelemetrySample> samples) {
  Impl& s = *impl_;
  std::lock_guard lock(s.m);
  s.accept_waiting();
  if (!samples.empty()) {
    if (std::isnan(s.t0)) s.t0 = samples.front().t_device_s;
    s.last_t = samples.back().t_device_s;
  }
  const std::size_t per = s.o.max_samples_per_message;
  for (std::size_t i = 0; i < samples.size(); i += per) {
    const auto part = samples.subspan(i, std::min(per, samples.size() - i));
    if (!s.clients.empty()) {
      const auto bytes = encode_samples(s.seq, part);
      std::vector<bool> gone(s.clients.size(), false);
      for (std::size_t c = 0; c < s.clients.size(); ++c) gone[c] = !s.send_to(s.clients[c], bytes, part.size());
      s.drop_closed(gone);
    }
    s.seq += part.size();
    s.st.samples += part.size();
  }
}

void LiveFeed::publish_status(LiveStatus status) {
  Impl& s = *impl_;
  std::lock_guard lock(s.m);
  s.accept_waiting();
  status.samples_published = s.seq;
  std::vector<bool> gone(s.clients.size(), false);
  for (std::size_t c = 0; c < s.clients.size(); ++c) {
    status.missed_messages = s.clients[c].missed_messages;
    status.missed_samples = s.clients[c].missed_samples;
    gone[c] = !s.send_to(s.clients[c], encode_live_message(status), 0);
  }
  s.drop_closed(gone);
}

void LiveFeed::publish_health_if_due(const Session& session) {
  const auto now = std::chrono::steady_clock::now();
  double job_t = 0;
  {
    std::lock_guard lock(impl_->m);
    if (now - impl_->last_status < std::chrono::seconds(1)) return;
    impl_->last_status = now;
    if (!std::isnan(impl_->t0)) job_t = impl_->last_t - impl_->t0;
  }
  const LinkHealth h = session.health();
  LiveStatus st;
  st.job_t_s = job_t;
  st.link_up = h.up;
  st.frames_per_s = h.frames_per_s;
  st.corrupt = h.decoder.corrupt;
  st.dropped = h.decoder.dropped;
  publish_status(st);
}

LiveFeedStats LiveFeed::stats() const {
  std::lock_guard lock(impl_->m);
  return impl_->st;
}

void LiveFeed::start(Session& session) {
  if (impl_->th.joinable()) throw std::logic_error("LiveFeed::start: already started");
  impl_->stop = false;
  impl_->th = std::thread([this, &session] {
    std::vector<TelemetrySample> batch;
    bool last = false;
    while (!last) {
      last = impl_->stop.load();
      batch.clear();
      session.take_samples(batch);
      publish(batch);
      publish_health_if_due(session);
      if (!last) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
}

void LiveFeed::stop() noexcept {
  if (!impl_ || !impl_->th.joinable()) return;
  impl_->stop = true;
  impl_->th.join();
}

// --- reader ----------------------------------------------------------------------

Result<std::unique_ptr<LiveFeedReader>> LiveFeedReader::connect(const std::string& name) {
  auto a = address(name);
  if (!a) return std::unexpected(a.error());
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  if (fd < 0) return imucal::fail(Errc::io_error, "live feed: socket: " + errno_text());
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a->first), a->second) != 0) {
    const int e = errno;
    ::close(fd);
    if (e == ECONNREFUSED || e == ENOENT)
      return imucal::fail(Errc::unavailable, fmt::format("no live feed @{} (nothing runs on that device now)", name));
    return imucal::fail(Errc::io_error, fmt::format("live feed @{}: {}", name, std::strerror(e)));
  }
  return std::unique_ptr<LiveFeedReader>(new LiveFeedReader(fd));
}

LiveFeedReader::~LiveFeedReader() {
  if (fd_ >= 0) ::close(fd_);
}

Result<std::optional<LiveMessage>> LiveFeedReader::next(int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  int rc = 0;
  do rc = ::poll(&p, 1, timeout_ms);
  while (rc < 0 && errno == EINTR);
  if (rc < 0) return imucal::fail(Errc::io_error, "live feed: poll: " + errno_text());
  if (rc == 0) return std::optional<LiveMessage>{};
  buf_.resize(kMaxDatagram);
  ssize_t n = 0;
  do n = ::recv(fd_, buf_.data(), buf_.size(), MSG_TRUNC);
  while (n < 0 && errno == EINTR);
  if (n < 0) {
    if (errno == ECONNRESET) return imucal::fail(Errc::link_lost, "the live feed closed (the job ended)");
    return imucal::fail(Errc::io_error, "live feed: recv: " + errno_text());
  }
  if (n == 0) return imucal::fail(Errc::link_lost, "the live feed closed (the job ended)");
  if (static_cast<std::size_t>(n) > buf_.size()) return bad_message(fmt::format("{} bytes, too long", n));
  auto m = decode_live_message(std::span<const std::uint8_t>(buf_.data(), static_cast<std::size_t>(n)));
  if (!m) return std::unexpected(m.error());
  return std::optional<LiveMessage>(std::move(*m));
}

}  // namespace gimbal

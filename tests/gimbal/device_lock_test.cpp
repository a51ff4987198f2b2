// The device lock on real PTYs: flock + the UUCP lock file, as root too.
#include <gimbal/device_lock.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/serial_port.hpp>

#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace gimbal {
namespace {

namespace fs = std::filesystem;

// What a UUCP lock file holds: the PID as 10 ASCII characters and a newline.
std::string fmt_pid(int pid) {
  char b[16];
  std::snprintf(b, sizeof b, "%10d\n", pid);
  return b;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct LockRig {
  LockRig() {
    auto p = Pty::open();
    EXPECT_TRUE(p) << p.error().what();
    pty = std::move(*p);
    dir = fs::temp_directory_path() / ("gimbal_lock_test_" + std::to_string(::getpid()) + "_" + std::to_string(++count));
    fs::create_directories(dir);
    options.lock_dir = dir;
  }
  ~LockRig() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  int open_device() const { return ::open(pty->slave_path().c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC); }
  fs::path lock_file() const { return dir / uucp_lock_name(pty->slave_path()); }

  static inline int count = 0;
  std::unique_ptr<Pty> pty;
  fs::path dir;
  DeviceLockOptions options;
};

// A PID that surely does not run: a child that has exited and been reaped.
int dead_pid() {
  const pid_t c = ::fork();
  if (c == 0) ::_exit(0);
  int status = 0;
  ::waitpid(c, &status, 0);
  return static_cast<int>(c);
}

TEST(DeviceLock, LockFileNamesFollowTheUucpConvention) {
  EXPECT_EQ(uucp_lock_name("/dev/ttyUSB0"), "LCK..ttyUSB0");
  EXPECT_EQ(uucp_lock_name("/dev/pts/3"), "LCK..pts_3");
  LockRig rig;
  // A symlink (gimbal-sim --link) meets the same lock as the device.
  const fs::path link = rig.dir / "gimbal0";
  fs::create_symlink(rig.pty->slave_path(), link);
  EXPECT_EQ(uucp_lock_name(link), uucp_lock_name(rig.pty->slave_path()));
  EXPECT_EQ(uucp_lock_name(rig.pty->slave_path()).rfind("LCK..pts_", 0), 0u);
}

TEST(DeviceLock, ParsesTheTenCharacterPid) {
  EXPECT_EQ(parse_uucp_lock("      1234\n"), 1234);
  EXPECT_EQ(parse_uucp_lock("1234"), 1234);
  EXPECT_EQ(parse_uucp_lock("4194304\n"), 4194304);
  EXPECT_FALSE(parse_uucp_lock(""));
  EXPECT_FALSE(parse_uucp_lock("\n"));
  EXPECT_FALSE(parse_uucp_lock("         0\n"));
  EXPECT_FALSE(parse_uucp_lock("pid 1234\n"));
  EXPECT_FALSE(parse_uucp_lock("12345678901\n"));
  EXPECT_FALSE(parse_uucp_lock(std::string_view("\xd2\x04\x00\x00", 4)));  // the old binary form
}

TEST(DeviceLock, HoldsBothLocksAndRefusesASecondOpenNamingTheHolder) {
  LockRig rig;
  const int fd1 = rig.open_device(), fd2 = rig.open_device();
  ASSERT_GE(fd1, 0);
  ASSERT_GE(fd2, 0);
  {
    auto first = DeviceLock::acquire(fd1, rig.pty->slave_path(), rig.options);
    ASSERT_TRUE(first) << first.error().what();
    EXPECT_EQ(first->lock_file(), rig.lock_file());
    EXPECT_EQ(slurp(rig.lock_file()), fmt_pid(::getpid()));
    EXPECT_FALSE(first->warning());
    // Another open file of the same device: the flock refuses it, in this process too.
    auto second = DeviceLock::acquire(fd2, rig.pty->slave_path(), rig.options);
    ASSERT_FALSE(second);
    EXPECT_EQ(second.error().code, imucal::Errc::busy);
    EXPECT_EQ(second.error().file, rig.pty->slave_path());
    EXPECT_NE(second.error().message.find("in use by PID " + std::to_string(::getpid()) + " ("), std::string::npos)
        << second.error().message;
    EXPECT_NE(second.error().message.find("gimbal_tests"), std::string::npos) << second.error().message;
    // The refused attempt left the holder's lock file alone.
    EXPECT_EQ(slurp(rig.lock_file()), fmt_pid(::getpid()));
  }
  EXPECT_FALSE(fs::exists(rig.lock_file()));
  {
    auto again = DeviceLock::acquire(fd2, rig.pty->slave_path(), rig.options);
    EXPECT_TRUE(again) << again.error().what();
  }
  ::close(fd1);
  ::close(fd2);
}

TEST(DeviceLock, AnotherProcessIsRefusedWithItsPid) {
  LockRig rig;
  int to_child[2], from_child[2];
  ASSERT_EQ(::pipe(to_child), 0);
  ASSERT_EQ(::pipe(from_child), 0);
  const std::string path = rig.pty->slave_path();
  const pid_t child = ::fork();
  if (child == 0) {
    // Only async-signal-safe calls here: open, flock, write, read, _exit.
    const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    const char ok = (fd >= 0 && ::flock(fd, LOCK_EX | LOCK_NB) == 0) ? 'y' : 'n';
    [[maybe_unused]] auto w = ::write(from_child[1], &ok, 1);
    char c;
    [[maybe_unused]] auto r = ::read(to_child[0], &c, 1);
    ::_exit(0);
  }
  char ok = 0;
  ASSERT_EQ(::read(from_child[0], &ok, 1), 1);
  ASSERT_EQ(ok, 'y');
  const int fd = rig.open_device();
  auto lock = DeviceLock::acquire(fd, path, rig.options);
  ASSERT_FALSE(lock);
  EXPECT_EQ(lock.error().code, imucal::Errc::busy);
  // No lock file from the child: the holder comes from /proc/locks.
  EXPECT_NE(lock.error().message.find("in use by PID " + std::to_string(child)), std::string::npos)
      << lock.error().message;
  EXPECT_FALSE(fs::exists(rig.lock_file()));
  [[maybe_unused]] auto w = ::write(to_child[1], "x", 1);
  int status = 0;
  ::waitpid(child, &status, 0);
  // The holder is gone, and with it its flock.
  {
    auto after = DeviceLock::acquire(fd, path, rig.options);
    EXPECT_TRUE(after) << after.error().what();
  }
  ::close(fd);
  for (int p : {to_child[0], to_child[1], from_child[0], from_child[1]}) ::close(p);
}

TEST(DeviceLock, StaleLockFileOfADeadPidIsRemovedAndTaken) {
  LockRig rig;
  const int dead = dead_pid();
  { std::ofstream(rig.lock_file()) << fmt_pid(dead); }
  const int fd = rig.open_device();
  {
    auto lock = DeviceLock::acquire(fd, rig.pty->slave_path(), rig.options);
    ASSERT_TRUE(lock) << lock.error().what();
    ASSERT_TRUE(lock->stale_removed());
    EXPECT_NE(lock->stale_removed()->find("of PID " + std::to_string(dead) + " (no such process)"), std::string::npos)
        << *lock->stale_removed();
    EXPECT_EQ(slurp(rig.lock_file()), fmt_pid(::getpid()));
  }
  ::close(fd);
}

TEST(DeviceLock, LiveForeignLockFileRefusesEvenWhenTheFlockIsFree) {
  LockRig rig;
  // minicom and screen take only the lock file: PID 1 always runs.
  { std::ofstream(rig.lock_file()) << fmt_pid(1); }
  const int fd = rig.open_device();
  auto lock = DeviceLock::acquire(fd, rig.pty->slave_path(), rig.options);
  ASSERT_FALSE(lock);
  EXPECT_EQ(lock.error().code, imucal::Errc::busy);
  EXPECT_NE(lock.error().message.find("in use by PID 1 "), std::string::npos) << lock.error().message;
  EXPECT_EQ(slurp(rig.lock_file()), fmt_pid(1));
  // and it let go of the flock it had taken
  EXPECT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  ::flock(fd, LOCK_UN);
  ::close(fd);
}

TEST(DeviceLock, LockFileWithoutAPidIsRefusedAndLeftAlone) {
  LockRig rig;
  { std::ofstream(rig.lock_file()) << "garbage\n"; }
  const int fd = rig.open_device();
  auto lock = DeviceLock::acquire(fd, rig.pty->slave_path(), rig.options);
  ASSERT_FALSE(lock);
  EXPECT_EQ(lock.error().code, imucal::Errc::io_error);
  EXPECT_NE(lock.error().message.find("holds no PID"), std::string::npos) << lock.error().message;
  EXPECT_EQ(slurp(rig.lock_file()), "garbage\n");
  ::close(fd);
}

TEST(DeviceLock, UnwritableLockFolderKeepsTheFlockAndSaysSo) {
  LockRig rig;
  DeviceLockOptions o;
  o.lock_dir = rig.dir / "missing";
  const int fd1 = rig.open_device(), fd2 = rig.open_device();
  {
    auto first = DeviceLock::acquire(fd1, rig.pty->slave_path(), o);
    ASSERT_TRUE(first) << first.error().what();
    EXPECT_TRUE(first->lock_file().empty());
    ASSERT_TRUE(first->warning());
    EXPECT_NE(first->warning()->find("not writable"), std::string::npos) << *first->warning();
    auto second = DeviceLock::acquire(fd2, rig.pty->slave_path(), o);
    ASSERT_FALSE(second);
    EXPECT_EQ(second.error().code, imucal::Errc::busy);
    EXPECT_NE(second.error().message.find("in use by PID " + std::to_string(::getpid())), std::string::npos)
        << second.error().message;
  }
  ::close(fd1);
  ::close(fd2);
}

TEST(SerialPortLock, SecondOpenOfTheSameTtyIsRefusedAndTheFirstKeepsWorking) {
  LockRig rig;
  SerialOptions so;
  so.baud = 1000000;
  so.lock_options = rig.options;
  auto first = SerialPort::open(rig.pty->slave_path(), so);
  ASSERT_TRUE(first) << first.error().what();
  auto second = SerialPort::open(rig.pty->slave_path(), so);
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, imucal::Errc::busy);
  EXPECT_NE(second.error().what().find(rig.pty->slave_path() + ": in use by PID " + std::to_string(::getpid())),
            std::string::npos)
      << second.error().what();
  // The first still carries bytes both ways.
  const std::array<std::uint8_t, 3> out{1, 2, 3};
  ASSERT_TRUE((*first)->write(out, (*first)->clock().now_ns() + 100'000'000));
  std::array<std::uint8_t, 8> in{};
  auto got = rig.pty->master().read(in, rig.pty->master().clock().now_ns() + 100'000'000);
  ASSERT_TRUE(got);
  EXPECT_EQ(*got, 3u);
  first->reset();
  EXPECT_FALSE(fs::exists(rig.lock_file()));
  auto third = SerialPort::open(rig.pty->slave_path(), so);
  EXPECT_TRUE(third) << third.error().what();
}

}  // namespace
}  // namespace gimbal

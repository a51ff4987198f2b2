#include <gimbal/usb_enumerate.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using gimbal::UsbGateway;

void write_file(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

// A fake /sys with: an FT232R at 1-1.2 (ttyUSB0), an FT2232 at 1-4 with two
// interfaces (ttyUSB1, ttyUSB2), an FTDI without driver at 1-5, a CDC-ACM board
// at 2-3 (ttyACM0, not FTDI), a device at 1-1 whose name prefixes 1-1.2, and a root hub.
class FakeSysfs : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("gimbal-sysfs-" + std::to_string(::getpid()) + "-" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    const fs::path d = root_ / "bus" / "usb" / "devices";
    write_file(d / "1-1.2" / "idVendor", "0403\n");
    write_file(d / "1-1.2" / "idProduct", "6001\n");
    write_file(d / "1-1.2" / "serial", "A50285BI\n");
    fs::create_directories(d / "1-1.2:1.0" / "ttyUSB0");
    write_file(d / "1-1.2:1.0" / "bInterfaceNumber", "00\n");

    write_file(d / "1-4" / "idVendor", "0403\n");
    write_file(d / "1-4" / "idProduct", "6010\n");
    write_file(d / "1-4" / "serial", "FT2232X\n");
    fs::create_directories(d / "1-4:1.1" / "ttyUSB2");
    fs::create_directories(d / "1-4:1.0" / "ttyUSB1");

    write_file(d / "1-5" / "idVendor", "0403\n");
    write_file(d / "1-5" / "idProduct", "6014\n");
    fs::create_directories(d / "1-5:1.0");

    write_file(d / "2-3" / "idVendor", "0483\n");
    write_file(d / "2-3" / "idProduct", "5740\n");
    fs::create_directories(d / "2-3:1.0" / "tty" / "ttyACM0");

    write_file(d / "1-1" / "idVendor", "05e3\n");
    write_file(d / "1-1" / "idProduct", "0608\n");
    fs::create_directories(d / "1-1:1.0");
    write_file(d / "usb1" / "idVendor", "1d6b\n");
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

TEST_F(FakeSysfs, FtdiInterfaceMapsToItsTtyUsbNode) {
  EXPECT_EQ(gimbal::usb_ttys(root_, "1-1.2"), std::vector<std::string>{"/dev/ttyUSB0"});
}

TEST_F(FakeSysfs, CdcAcmInterfaceMapsThroughItsTtyFolder) {
  EXPECT_EQ(gimbal::usb_ttys(root_, "2-3"), std::vector<std::string>{"/dev/ttyACM0"});
}

TEST_F(FakeSysfs, MultiInterfaceChipListsTtysInInterfaceOrder) {
  EXPECT_EQ(gimbal::usb_ttys(root_, "1-4"), (std::vector<std::string>{"/dev/ttyUSB1", "/dev/ttyUSB2"}));
}

TEST_F(FakeSysfs, PortPathPrefixDoesNotMatchADeeperPort) {
  EXPECT_TRUE(gimbal::usb_ttys(root_, "1-1").empty());  // 1-1.2:1.0 belongs to another device
  EXPECT_TRUE(gimbal::usb_ttys(root_, "").empty());
  EXPECT_TRUE(gimbal::usb_ttys(root_, "9-9").empty());
}

TEST_F(FakeSysfs, SysfsEnumerationListsOnlyFtdiGatewaysWithSerialAndTty) {
  const auto gw = gimbal::enumerate_gateways_sysfs(root_);
  ASSERT_EQ(gw.size(), 3u);
  EXPECT_EQ(gw[0].port_path, "1-1.2");
  EXPECT_EQ(gw[0].product_id, 0x6001);
  EXPECT_EQ(gw[0].serial, "A50285BI");
  EXPECT_EQ(gw[0].tty_paths, std::vector<std::string>{"/dev/ttyUSB0"});
  EXPECT_TRUE(gw[0].problem.empty());
  EXPECT_EQ(gw[1].port_path, "1-4");
  EXPECT_EQ(gw[1].tty_paths.size(), 2u);
  EXPECT_EQ(gw[2].port_path, "1-5");
  EXPECT_TRUE(gw[2].serial.empty());
  EXPECT_TRUE(gw[2].tty_paths.empty());
  EXPECT_NE(gw[2].problem.find("ftdi_sio"), std::string::npos) << gw[2].problem;
}

TEST(UsbEnumerate, MissingSysfsTreeGivesAnEmptyList) {
  EXPECT_TRUE(gimbal::enumerate_gateways_sysfs("/nonexistent-sysfs-root").empty());
  EXPECT_TRUE(gimbal::usb_ttys("/nonexistent-sysfs-root", "1-1").empty());
}

TEST(UsbEnumerate, FtdiProductTable) {
  for (std::uint16_t pid : {0x6001, 0x6015, 0x6010, 0x6011, 0x6014}) {
    EXPECT_TRUE(gimbal::is_ftdi_gateway(0x0403, pid)) << std::hex << pid;
    EXPECT_NE(gimbal::ftdi_model_name(pid), "unknown");
  }
  EXPECT_FALSE(gimbal::is_ftdi_gateway(0x0403, 0x1234));
  EXPECT_FALSE(gimbal::is_ftdi_gateway(0x0483, 0x6001));
  EXPECT_EQ(gimbal::ftdi_gateway_product_ids().size(), 5u);
}

TEST(UsbEnumerate, LiveEnumerationListsOnlyFtdiGateways) {
  auto gw = gimbal::enumerate_gateways();
  if (!gw) {
    ASSERT_EQ(gw.error().code, imucal::Errc::unavailable) << gw.error().what();
    GTEST_SKIP() << gw.error().message;
  }
  for (const UsbGateway& g : *gw) {
    EXPECT_TRUE(gimbal::is_ftdi_gateway(g.vendor_id, g.product_id));
    EXPECT_FALSE(g.port_path.empty());
  }
  if (gw->empty()) GTEST_SKIP() << "no gateway found (no FTDI device plugged in)";
}

}  // namespace

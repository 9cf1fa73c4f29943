// The bus log's lines (actuator_gw/can_log_format.hpp) against candump's log format (can-utils, candump -L):
// the expected strings are what candump 2020.11 wrote for the same frames (sent with cansend on vcan0 in the
// user-mode guest; error frames as its lib.c prints them: CAN_ERR_FLAG | class, 8 hex digits, 8 data bytes).
// tests/deploy/can_log_vcan_test.py compares can_log and candump on a real vcan.
#include <gtest/gtest.h>

#include <string>

#include "actuator_gw/can_log_format.hpp"

namespace {

using hil::can::CanFrame;

CanFrame data(uint32_t id, std::initializer_list<uint8_t> bytes, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.dlc = static_cast<uint8_t>(bytes.size());
  std::size_t i = 0;
  for (const uint8_t b : bytes) f.data[i++] = b;
  return f;
}

CanFrame remote(uint32_t id, uint8_t dlc, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.remote = true;
  f.dlc = dlc;
  return f;
}

std::string line(const CanFrame& f, int64_t stamp_ns = 1798150718498336000LL, const char* iface = "vcan0",
                 std::size_t width = 0) {
  std::string s;
  hil::can::append_candump_line(s, stamp_ns, iface, f, width);
  return s;
}

TEST(CanLogFormat, DataFramesAsCandumpWritesThem) {
  EXPECT_EQ(line(data(0x181, {0x01, 0x23, 0x45, 0x67, 0x89, 0xAB, 0xCD, 0xEF})),
            "(1798150718.498336) vcan0 181#0123456789ABCDEF\n");
  EXPECT_EQ(line(data(0x000, {})), "(1798150718.498336) vcan0 000#\n");
  EXPECT_EQ(line(data(0x080, {})), "(1798150718.498336) vcan0 080#\n");
  EXPECT_EQ(line(data(0x7FF, {0x11})), "(1798150718.498336) vcan0 7FF#11\n");
  EXPECT_EQ(line(data(0x123, {0x01, 0x02})), "(1798150718.498336) vcan0 123#0102\n");
}

TEST(CanLogFormat, EveryDlcFromZeroToEight) {
  const char* expected[] = {"", "00", "0001", "000102", "00010203", "0001020304", "000102030405", "00010203040506",
                            "0001020304050607"};
  for (uint8_t dlc = 0; dlc <= 8; ++dlc) {
    CanFrame f;
    f.id = 0x2A5;
    f.dlc = dlc;
    for (uint8_t i = 0; i < dlc; ++i) f.data[i] = i;
    EXPECT_EQ(line(f), std::string("(1798150718.498336) vcan0 2A5#") + expected[dlc] + "\n") << "DLC " << int(dlc);
  }
  CanFrame over = data(0x2A5, {1, 2, 3, 4, 5, 6, 7, 8});
  over.dlc = 15;  // never more than 8 bytes (the transport clamps too)
  EXPECT_EQ(line(over), "(1798150718.498336) vcan0 2A5#0102030405060708\n");
}

TEST(CanLogFormat, ExtendedIdentifiersHaveEightDigits) {
  EXPECT_EQ(line(data(0x1FFFFFFF, {0x01, 0x02}, true)), "(1798150718.498336) vcan0 1FFFFFFF#0102\n");
  EXPECT_EQ(line(data(0x00000001, {0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF, 0x00, 0x11}, true)),
            "(1798150718.498336) vcan0 00000001#AABBCCDDEEFF0011\n");
  EXPECT_EQ(line(data(0x181, {}, true)), "(1798150718.498336) vcan0 00000181#\n");
}

TEST(CanLogFormat, RemoteFramesWithTheirDlcWhenNotZero) {
  EXPECT_EQ(line(remote(0x123, 0)), "(1798150718.498336) vcan0 123#R\n");
  EXPECT_EQ(line(remote(0x123, 4)), "(1798150718.498336) vcan0 123#R4\n");
  EXPECT_EQ(line(remote(0x123, 8)), "(1798150718.498336) vcan0 123#R8\n");
  EXPECT_EQ(line(remote(0x12345678, 0, true)), "(1798150718.498336) vcan0 12345678#R\n");
  EXPECT_EQ(line(remote(0x12345678, 3, true)), "(1798150718.498336) vcan0 12345678#R3\n");
}

TEST(CanLogFormat, ErrorFramesCarryTheErrorFlagAndClass) {
  CanFrame e;
  e.error = true;
  e.id = 0x004;  // CAN_ERR_CRTL
  e.dlc = 8;
  e.data = {0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00};  // CAN_ERR_CRTL_RX_WARNING
  EXPECT_EQ(line(e), "(1798150718.498336) vcan0 20000004#0004000000000000\n");
  e.id = 0x040;  // CAN_ERR_BUSOFF, no data bytes of interest
  e.data = {};
  EXPECT_EQ(line(e), "(1798150718.498336) vcan0 20000040#0000000000000000\n");
  e.remote = true;  // there are no remote error frames: printed as an error frame
  EXPECT_EQ(line(e), "(1798150718.498336) vcan0 20000040#0000000000000000\n");
}

TEST(CanLogFormat, StampsInMicrosecondsTruncatedAndPadded) {
  const CanFrame f = data(0x080, {});
  EXPECT_EQ(line(f, 1700000000123456789LL), "(1700000000.123456) vcan0 080#\n");  // truncated, as timeval
  EXPECT_EQ(line(f, 1700000000000000999LL), "(1700000000.000000) vcan0 080#\n");
  EXPECT_EQ(line(f, 5000001000LL), "(0000000005.000001) vcan0 080#\n");      // %010lu.%06lu
  EXPECT_EQ(line(f, 0), "(0000000000.000000) vcan0 080#\n");
}

TEST(CanLogFormat, SeveralInterfacesAreAlignedToTheLongestName) {
  EXPECT_EQ(line(data(0x080, {}), 1700000000000000000LL, "can0", 5), "(1700000000.000000)  can0 080#\n");
  EXPECT_EQ(line(data(0x080, {}), 1700000000000000000LL, "vcan0", 5), "(1700000000.000000) vcan0 080#\n");
}

TEST(CanLogFormat, LinesAppend) {
  std::string s;
  hil::can::append_candump_line(s, 1700000000000000000LL, "vcan0", data(0x080, {}));
  hil::can::append_candump_line(s, 1700000000010000000LL, "vcan0", data(0x181, {0x05}));
  EXPECT_EQ(s, "(1700000000.000000) vcan0 080#\n(1700000000.010000) vcan0 181#05\n");
}

}  // namespace

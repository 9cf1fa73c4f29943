// The CAN codec: every frame of the protocol round-trips with the documented byte layout, and malformed
// frames are rejected with the right reason.
#include "actuator_gw/can_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace hil::can {
namespace {

CanFrame frame(uint32_t id, std::initializer_list<uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<uint8_t>(bytes.size());
  std::size_t i = 0;
  for (uint8_t b : bytes) f.data[i++] = b;
  return f;
}

TEST(CanCodec, RpdoLayoutIsControlWordThenInt32ForceLittleEndian) {
  Rpdo p;
  p.node_id = 5;
  p.control.enable = true;
  p.control.counter = 0x2A;
  p.force_setpoint_N = -100000;  // 0xFFFE7960
  const CanFrame f = encode(p);
  EXPECT_EQ(f.id, 0x205u);
  ASSERT_EQ(f.dlc, 6);
  EXPECT_EQ(f.data[0], 0x01);
  EXPECT_EQ(f.data[1], 0x2A);
  EXPECT_EQ(f.data[2], 0x60);
  EXPECT_EQ(f.data[3], 0x79);
  EXPECT_EQ(f.data[4], 0xFE);
  EXPECT_EQ(f.data[5], 0xFF);
  const DecodeResult r = decode(f);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(std::get<Rpdo>(*r.message), p);
}

TEST(CanCodec, TpdoCarriesInt24ForceAndStrokeWithSignExtension) {
  Tpdo t;
  t.node_id = 127;
  t.status.state = DeviceState::kFaultHold;
  t.status.stuck = true;
  t.status.fault_present = true;
  t.status.counter_echo = 200;
  t.force_N = -kMaxWireForce_N;
  t.stroke_um = -12345;
  const CanFrame f = encode(t);
  EXPECT_EQ(f.id, 0x1FFu);
  ASSERT_EQ(f.dlc, 8);
  EXPECT_EQ(f.data[0], 0x03 | 0x10 | 0x40);
  EXPECT_EQ(f.data[1], 200);
  const DecodeResult r = decode(f);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(std::get<Tpdo>(*r.message), t);
  EXPECT_EQ(std::get<Tpdo>(*r.message).force_N, -kMaxWireForce_N);
}

TEST(CanCodec, EveryMessageKindRoundTrips) {
  const Message messages[] = {
      NmtCommand{NmtCommandSpecifier::kStart, 0},
      NmtCommand{NmtCommandSpecifier::kResetNode, 12},
      Sync{0},
      Sync{240},
      Emergency{3, emcy::kPressureLoss, error_register::kGeneric | error_register::kManufacturer,
                DeviceState::kFaultDisabled, 7},
      Heartbeat{9, NmtState::kOperational},
      Heartbeat{9, NmtState::kBootUp},
  };
  for (const Message& m : messages) {
    const DecodeResult r = decode(encode(m));
    ASSERT_TRUE(r.ok()) << describe(m) << ": " << r.reason;
    EXPECT_EQ(*r.message, m) << describe(m);
  }
  EXPECT_EQ(encode(Sync{0}).dlc, 0);
  EXPECT_EQ(encode(Sync{7}).dlc, 1);
  EXPECT_EQ(encode(Emergency{3, emcy::kStuck, 0, DeviceState::kFaultHold, 0}).id, 0x083u);
  EXPECT_EQ(encode(Heartbeat{9, NmtState::kOperational}).id, 0x709u);
}

TEST(CanCodec, RejectsWrongDlcWithReason) {
  const DecodeResult r = decode(frame(0x201, {0x01, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(r.error, DecodeError::kWrongDlc);
  EXPECT_FALSE(r.message);
  EXPECT_NE(r.reason.find("RPDO1 needs DLC 6, got 5"), std::string::npos) << r.reason;
  EXPECT_EQ(decode(frame(0x181, {1, 2, 3})).error, DecodeError::kWrongDlc);
  EXPECT_EQ(decode(frame(0x701, {})).error, DecodeError::kWrongDlc);
  EXPECT_EQ(decode(frame(0x080, {1, 2})).error, DecodeError::kWrongDlc);
  CanFrame too_long = frame(0x181, {});
  too_long.dlc = 9;
  EXPECT_EQ(decode(too_long).error, DecodeError::kWrongDlc);
}

TEST(CanCodec, RejectsUnknownAndForeignIdentifiers) {
  EXPECT_EQ(decode(frame(0x123, {0x11})).error, DecodeError::kUnknownCobId);
  EXPECT_EQ(decode(frame(0x180, {0, 0, 0, 0, 0, 0, 0, 0})).error, DecodeError::kUnknownCobId);  // node 0
  EXPECT_EQ(decode(frame(0x281, {0, 0, 0, 0, 0, 0, 0, 0})).error, DecodeError::kUnknownCobId);  // TPDO2 unused
  EXPECT_EQ(decode(frame(0x601, {0x40, 0, 0x10, 0, 0, 0, 0, 0})).error, DecodeError::kUnknownCobId);  // SDO
  CanFrame ext = frame(0x181, {0, 0, 0, 0, 0, 0, 0, 0});
  ext.extended = true;
  EXPECT_EQ(decode(ext).error, DecodeError::kExtendedFrame);
  CanFrame rtr = frame(0x181, {});
  rtr.remote = true;
  EXPECT_EQ(decode(rtr).error, DecodeError::kRemoteFrame);
}

TEST(CanCodec, RejectsOutOfRangeValues) {
  // 0x00800000 = 8388608 N > kMaxWireForce_N
  EXPECT_EQ(decode(frame(0x201, {0x01, 0x00, 0x00, 0x00, 0x80, 0x00})).error, DecodeError::kForceOutOfRange);
  DecodeLimits limits;
  limits.force_limit_N = 100000;
  Rpdo p;
  p.force_setpoint_N = 100001;
  EXPECT_EQ(decode(encode(p), limits).error, DecodeError::kForceOutOfRange);
  p.force_setpoint_N = -100000;
  EXPECT_TRUE(decode(encode(p), limits).ok());
  EXPECT_EQ(decode(frame(0x080, {0})).error, DecodeError::kInvalidSyncCounter);
  EXPECT_EQ(decode(frame(0x080, {241})).error, DecodeError::kInvalidSyncCounter);
  EXPECT_EQ(decode(frame(0x000, {0x03, 1})).error, DecodeError::kUnknownNmtCommand);
  EXPECT_EQ(decode(frame(0x000, {0x01, 128})).error, DecodeError::kInvalidNodeId);
  EXPECT_EQ(decode(frame(0x701, {0x06})).error, DecodeError::kInvalidNmtState);
  EXPECT_EQ(decode(frame(0x181, {0x05, 0, 0, 0, 0, 0, 0, 0})).error, DecodeError::kInvalidDeviceState);
  EXPECT_EQ(decode(frame(0x201, {0x10, 0, 0, 0, 0, 0})).error, DecodeError::kReservedBitsSet);
  EXPECT_EQ(decode(frame(0x081, {0, 0, 0, 0, 0, 0, 0, 1})).error, DecodeError::kReservedBitsSet);
}

TEST(CanCodec, EncodeRefusesWhatTheWireCannotCarry) {
  Rpdo p;
  p.node_id = 0;
  EXPECT_THROW(encode(p), std::invalid_argument);
  p.node_id = 1;
  p.force_setpoint_N = kMaxWireForce_N + 1;
  EXPECT_THROW(encode(p), std::invalid_argument);
  Tpdo t;
  t.stroke_um = kInt24Max + 1;
  EXPECT_THROW(encode(t), std::invalid_argument);
  EXPECT_THROW(encode(Sync{241}), std::invalid_argument);
}

TEST(CanCodec, ScalingRoundsSaturatesAndFlagsNaN) {
  bool limited = false, invalid = false;
  EXPECT_EQ(force_to_wire(1234.4, &limited, &invalid), 1234);
  EXPECT_EQ(force_to_wire(-1234.6), -1235);
  EXPECT_EQ(force_to_wire(1e9, &limited, &invalid), kMaxWireForce_N);
  EXPECT_TRUE(limited);
  EXPECT_EQ(force_to_wire(std::numeric_limits<double>::quiet_NaN(), &limited, &invalid), 0);
  EXPECT_TRUE(invalid);
  EXPECT_EQ(stroke_to_wire(0.0123456), 12346);
  EXPECT_DOUBLE_EQ(stroke_from_wire(-250), -250e-6);
}

TEST(CanCodec, ClassifiesBusOffAndRestartErrorFrames) {
  CanFrame f;
  f.error = true;
  f.id = 0x40 | 0x04;  // CAN_ERR_BUSOFF | CAN_ERR_CRTL
  f.dlc = 8;
  f.data[1] = 0x20;  // CAN_ERR_CRTL_TX_PASSIVE
  const BusErrorReport r = classify_error_frame(f);
  EXPECT_TRUE(r.bus_off);
  EXPECT_TRUE(r.controller_problem);
  EXPECT_TRUE(r.error_passive);
  EXPECT_FALSE(r.restarted);
  EXPECT_NE(r.text.find("bus-off"), std::string::npos);
  f.id = 0x100;  // CAN_ERR_RESTARTED
  EXPECT_TRUE(classify_error_frame(f).restarted);
  EXPECT_EQ(decode(f).error, DecodeError::kErrorFrame);
}

TEST(CanCodec, BusBitsIncludeWorstCaseStuffing) {
  CanFrame f;
  f.dlc = 8;
  EXPECT_EQ(frame_bits_on_wire(f), 47u + 64u + (34u + 64u - 1u) / 4u);  // 135
  f.dlc = 0;
  EXPECT_EQ(frame_bits_on_wire(f), 47u + 8u);
}

}  // namespace
}  // namespace hil::can

// ---- acceptance filters (the transport hands them to the kernel, CAN_RAW_FILTER) ----
namespace {
bool passes(const std::vector<hil::can::CanIdFilter>& f, uint32_t id, bool extended = false, bool remote = false) {
  hil::can::CanFrame frame;
  frame.id = id;
  frame.extended = extended;
  frame.remote = remote;
  return hil::can::accepted(frame, f.data(), f.size());
}
}  // namespace

TEST(CanCodec, TheMastersFiltersPassEveryCobIdRangeOfTheProtocolAndNothingElse) {
  const auto f = hil::can::master_accept_filters();
  int passed = 0;
  for (uint32_t id = 0; id <= hil::can::kMaxStandardId; ++id) {
    const bool in_protocol = id == 0x000 || (id >= 0x080 && id <= 0x0FF) || (id >= 0x180 && id <= 0x27F) ||
                             (id >= 0x700 && id <= 0x77F);
    EXPECT_EQ(passes(f, id), in_protocol) << std::hex << id;
    passed += passes(f, id);
  }
  EXPECT_EQ(passed, 1 + 128 + 256 + 128);  // a quarter of a random flood's ids
  // Frames the codec decodes as foreign or malformed are still seen: another master's SYNC, NMT and RPDO1,
  // a TPDO1 and a heartbeat of an unknown node.
  for (uint32_t id : {0x000u, 0x080u, 0x201u, 0x1FFu, 0x77Fu}) EXPECT_TRUE(passes(f, id)) << std::hex << id;
  EXPECT_FALSE(passes(f, 0x181, /*extended=*/true));
  EXPECT_FALSE(passes(f, 0x181, false, /*remote=*/true));
  hil::can::CanFrame error;
  error.error = true;
  error.id = 0x40;
  EXPECT_TRUE(hil::can::accepted(error, f.data(), f.size()));  // error frames are not filtered here
}

TEST(CanCodec, ANodesFiltersPassNmtSyncAndItsOwnRpdo1Only) {
  const auto f = hil::can::node_accept_filters({3, 5, 5});
  EXPECT_EQ(f.size(), 4u);  // NMT, SYNC, RPDO1 of 3 and 5 (once)
  for (uint32_t id = 0; id <= hil::can::kMaxStandardId; ++id)
    EXPECT_EQ(passes(f, id), id == 0x000 || id == 0x080 || id == 0x203 || id == 0x205) << std::hex << id;
  EXPECT_TRUE(hil::can::accepted(hil::can::CanFrame{}, nullptr, 0));  // no filter: every frame
}

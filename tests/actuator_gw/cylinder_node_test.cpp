// The simulated cylinder: force dynamics, NMT, RPDO/SYNC/TPDO exchange, node-side watchdog and faults.
#include "actuator_gw/cylinder_node.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace hil::can {
namespace {

CylinderNodeConfig config() {
  CylinderNodeConfig c;
  c.name = "A01";
  c.node_id = 4;
  c.dynamics.force_max_N = 1000.0;
  c.dynamics.time_constant_s = 0.01;
  c.dynamics.rate_limit_N_per_s = 1e6;
  c.control_period_s = 0.01;
  return c;
}

Rpdo command(double force_N, bool hold = false, uint8_t counter = 1) {
  Rpdo p;
  p.node_id = 4;
  p.control.enable = true;
  p.control.hold = hold;
  p.control.counter = counter;
  p.force_setpoint_N = force_to_wire(force_N);
  return p;
}

// Sends RPDO + SYNC, returns the TPDO answer.
Tpdo period(CylinderNode& node, const Rpdo& p) {
  node.receive(encode(p));  // EMCYs (for example an error reset) are not looked at here
  const auto out = node.receive(encode(Sync{1}));
  for (const auto& f : out) {
    const DecodeResult r = decode(f);
    if (r.ok() && std::holds_alternative<Tpdo>(*r.message)) return std::get<Tpdo>(*r.message);
  }
  ADD_FAILURE() << "no TPDO after SYNC";
  return {};
}

CylinderNode operational() {
  CylinderNode node(config());
  node.power_on(0.0);
  node.receive(encode(NmtCommand{NmtCommandSpecifier::kStart, 0}));
  return node;
}

TEST(CylinderDynamics, FirstOrderRateLimitAndSaturation) {
  CylinderDynamicsParams p;
  p.time_constant_s = 0.01;
  p.rate_limit_N_per_s = 1e9;
  p.force_max_N = 100.0;
  CylinderStep s = step_cylinder_force(p, 0.0, 50.0, 0.01);
  EXPECT_NEAR(s.force_N, 50.0 * (1.0 - std::exp(-1.0)), 1e-9);
  EXPECT_FALSE(s.limited);
  p.rate_limit_N_per_s = 1000.0;  // 10 N per 10 ms
  s = step_cylinder_force(p, 0.0, 50.0, 0.01);
  EXPECT_DOUBLE_EQ(s.force_N, 10.0);
  EXPECT_TRUE(s.limited);
  p.time_constant_s = 0.0;
  p.rate_limit_N_per_s = 1e9;
  s = step_cylinder_force(p, 0.0, 500.0, 0.01);
  EXPECT_DOUBLE_EQ(s.force_N, 100.0);
  EXPECT_TRUE(s.limited);
  EXPECT_FALSE(p.validate().empty() == false);
  p.force_max_N = -1.0;
  EXPECT_FALSE(p.validate().empty());
}

TEST(CylinderNode, BootsPreOperationalAndIgnoresPdosUntilStarted) {
  CylinderNode node(config());
  const auto boot = node.power_on(0.0);
  ASSERT_EQ(boot.size(), 1u);
  EXPECT_EQ(boot[0].id, 0x704u);
  EXPECT_EQ(boot[0].data[0], 0x00);
  EXPECT_EQ(node.nmt_state(), NmtState::kPreOperational);
  node.receive(encode(command(500.0)));
  EXPECT_TRUE(node.receive(encode(Sync{1})).empty());  // no TPDO while pre-operational
  EXPECT_EQ(node.device_state(), DeviceState::kNotReady);
  node.receive(encode(NmtCommand{NmtCommandSpecifier::kStart, 5}));  // another node
  EXPECT_EQ(node.nmt_state(), NmtState::kPreOperational);
  node.receive(encode(NmtCommand{NmtCommandSpecifier::kStart, 4}));
  EXPECT_EQ(node.nmt_state(), NmtState::kOperational);
  const auto hb = node.poll(0.2);
  ASSERT_EQ(hb.size(), 1u);
  EXPECT_EQ(hb[0].data[0], 0x05);
}

TEST(CylinderNode, TracksSetpointAppliedAtSyncAndHoldsOnRequest) {
  CylinderNode node = operational();
  Tpdo t{};
  for (int k = 0; k < 50; ++k) t = period(node, command(800.0, false, static_cast<uint8_t>(k)));
  EXPECT_EQ(t.status.state, DeviceState::kActive);
  EXPECT_NEAR(t.force_N, 800, 1);
  EXPECT_EQ(t.status.counter_echo, 49);
  t = period(node, command(-800.0, true));
  EXPECT_EQ(t.status.state, DeviceState::kHold);
  EXPECT_NEAR(t.force_N, 800, 1);  // holds the force it had on entering HOLD
}

TEST(CylinderNode, RejectsOutOfRangeAndMalformedRpdoWithEmcyAndChangesNothing) {
  CylinderNode node = operational();
  for (int k = 0; k < 20; ++k) period(node, command(300.0));
  const double before = node.force_N();
  Rpdo big = command(0.0);
  big.force_setpoint_N = 1001;  // beyond force_max_N = 1000
  const auto answer = node.receive(encode(big));
  ASSERT_EQ(answer.size(), 1u);
  const DecodeResult r = decode(answer[0]);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(std::get<Emergency>(*r.message).error_code, emcy::kSetpointOutOfRange);
  CanFrame short_rpdo = encode(command(-500.0));
  short_rpdo.dlc = 4;
  ASSERT_EQ(node.receive(short_rpdo).size(), 1u);
  EXPECT_EQ(node.rejected_rpdos(), 2u);
  EXPECT_EQ(node.device_state(), DeviceState::kActive);
  EXPECT_DOUBLE_EQ(node.active_setpoint_N(), 300.0);
  EXPECT_NEAR(node.force_N(), before, 1e-9);
}

TEST(CylinderNode, NodeSideWatchdogHoldsAfterMissingRpdos) {
  CylinderNode node = operational();
  period(node, command(200.0));
  std::vector<CanFrame> out;
  for (int k = 0; k < 3; ++k) out = node.receive(encode(Sync{1}));
  EXPECT_EQ(node.device_state(), DeviceState::kHold);
  bool life_guard = false;
  for (const auto& f : out) {
    const DecodeResult r = decode(f);
    if (r.ok() && std::holds_alternative<Emergency>(*r.message))
      life_guard = std::get<Emergency>(*r.message).error_code == emcy::kLifeGuard;
  }
  EXPECT_TRUE(life_guard);
}

TEST(CylinderNode, FaultsStuckPressureLossAndSilent) {
  CylinderNode node = operational();
  for (int k = 0; k < 30; ++k) period(node, command(600.0));
  auto e = node.set_fault(CylinderFault::kStuck, true);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(std::get<Emergency>(*decode(e[0]).message).error_code, emcy::kStuck);
  const double frozen = node.force_N();
  Tpdo t = period(node, command(-600.0));
  EXPECT_EQ(t.status.state, DeviceState::kFaultHold);
  EXPECT_TRUE(t.status.stuck);
  EXPECT_DOUBLE_EQ(node.force_N(), frozen);

  node.set_fault(CylinderFault::kPressureLoss, true);
  for (int k = 0; k < 5; ++k) t = period(node, command(600.0));
  EXPECT_EQ(t.status.state, DeviceState::kFaultDisabled);
  EXPECT_DOUBLE_EQ(node.force_N(), frozen);  // still stuck
  node.set_fault(CylinderFault::kStuck, false);
  for (int k = 0; k < 100; ++k) t = period(node, command(600.0));
  EXPECT_NEAR(node.force_N(), 0.0, 1.0);  // pressure gone: decays to zero
  node.set_fault(CylinderFault::kPressureLoss, false);
  Rpdo reset = command(0.0);
  reset.control.fault_reset = true;
  reset.control.enable = false;
  t = period(node, reset);
  EXPECT_EQ(t.status.state, DeviceState::kHold);

  node.set_fault(CylinderFault::kSilent, true);
  EXPECT_TRUE(node.receive(encode(Sync{1})).empty());
  EXPECT_TRUE(node.poll(10.0).empty());
  node.set_fault(CylinderFault::kSilent, false);
  EXPECT_FALSE(node.receive(encode(Sync{1})).empty());
}

}  // namespace
}  // namespace hil::can

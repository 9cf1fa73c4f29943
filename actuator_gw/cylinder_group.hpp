#pragma once
// A gateway of one interface group (actuator_gw --interface IFACE..., docs/actuator_gw.md, "Several gateways"):
// which of the building's cylinders it drives, and how its topics keep the building's full width.
// Library hil_gateway_loop; pure.
//
//   CylinderGroup   the building's configuration reduced to the cylinders on the given interfaces (building
//                   order kept); an interface without a cylinder in the building is a CanConfigError (exit 2).
//   narrow          mpc/command at the building's width -> the group's forces (by index). A command of another
//                   width is rejected (CommandSample::rejected, reported by the Gateway as kCommandRejected
//                   with both widths): it never reaches the bus, however its width compares with the group's.
//   widen           the group's ActuatorState -> the building's width: the group's cylinders at their
//                   places, every other cylinder "not carried" (status exactly kStatusNotCarried, force 0 N,
//                   stroke 0 m; idl/actuator_status.hpp). Consumers merge the groups' samples per stamp
//                   (idl/actuator_state_merge.hpp).
//   GroupGatewayIo  a GatewayIo around another: take_command narrows, publish_state widens, the rest passes
//                   through; the started text names the group. The GatewayLoop runs on the group's
//                   configuration and never sees the other cylinders.
#include <cstddef>
#include <string>
#include <vector>

#include "actuator_gw/can_config.hpp"
#include "actuator_gw/gateway.hpp"
#include "actuator_gw/gateway_loop.hpp"

namespace hil::can {

class CylinderGroup {
 public:
  CylinderGroup(const CanConfig& building, const std::vector<std::string>& interfaces);

  const CanConfig& config() const { return group_; }
  std::size_t width() const { return width_; }
  const std::vector<std::size_t>& indices() const { return indices_; }
  CommandSample narrow(const CommandSample& full) const;
  StateSample widen(const StateSample& group) const;
  // "interfaces vcan1, vcan2: 38 of 76 cylinders"
  std::string describe() const;

 private:
  CanConfig group_;
  std::vector<std::string> interfaces_;
  std::vector<std::size_t> indices_;
  std::size_t width_ = 0;
};

class GroupGatewayIo final : public GatewayIo {
 public:
  GroupGatewayIo(GatewayIo& inner, const CylinderGroup& group) : inner_(inner), group_(group) {}

  bool await_command_writer(std::chrono::milliseconds timeout) override { return inner_.await_command_writer(timeout); }
  bool take_command(CommandSample& command, std::chrono::milliseconds timeout) override;
  uint64_t drop_queued_commands() override { return inner_.drop_queued_commands(); }
  std::optional<std::string> participant_rejected() override { return inner_.participant_rejected(); }
  CanBus& open_bus(const std::vector<std::string>& interfaces, int min_txqueuelen) override {
    return inner_.open_bus(interfaces, min_txqueuelen);
  }
  void open_outputs() override { inner_.open_outputs(); }
  void publish_state(const StateSample& state) override { inner_.publish_state(group_.widen(state)); }
  void publish_health(const HealthReport& report) override { inner_.publish_health(report); }
  void report_started(const std::string& text) override { inner_.report_started(text + " (" + group_.describe() + ")"); }
  int64_t now_ns() override { return inner_.now_ns(); }
  int64_t realtime_ns() override { return inner_.realtime_ns(); }
  bool stop_requested() override { return inner_.stop_requested(); }
  std::optional<int64_t> command_clock_delta_min_ns() override { return inner_.command_clock_delta_min_ns(); }

 private:
  GatewayIo& inner_;
  const CylinderGroup& group_;
};

}  // namespace hil::can

#pragma once
// GatewayIo over DDS and SocketCAN (actuator_gw/gateway_loop.hpp): actuator_gw's topics on the participant of
// a hil::dds::Process (idl/process_startup.hpp) and its CAN interfaces.
//   in:  mpc/command (ActuatorCommand), from the constructor on; DDS Security rejections (RejectionWatch)
//   out: actuators/state (ActuatorState), actuators/health (HealthEvent: the events that name cylinders,
//        the channel the mpc acts on), system/health through the Process (every event, logged there)
//   bus: SocketCanTransport on the interfaces open_bus() names; the mpc/command reader's eventfd ends its
//        receive wait, so a command wakes the loop at once (in the user-mode guest every idle wake-up costs
//        system calls of about 0.1 ms)
// Health events leave from a thread of their own (AsyncPublisher, actuator_gw/async_publisher.hpp) so that
// the CAN loop never waits for DDS; they are stamped with the host's CLOCK_REALTIME when posted (source
// "actuator_gw"); one the queue has no room for is logged here and dropped.
//
// Lifecycle: construct on the Process (creates the mpc/command reader); the loop calls open_outputs() once
// (the actuators/state writer, then actuators/health and the publisher thread: that order, see
// docs/actuator_gw.md, "What is missing") and open_bus() at most once; after the loop close() flushes the
// publisher (2 s) and both writers (0.5 s each); then the caller ends the Process (finish).
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/async_publisher.hpp"
#include "actuator_gw/gateway_loop.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/dds.hpp"
#include "idl/process_startup.hpp"

namespace hil::can {

class GatewayDdsIo final : public GatewayIo {
 public:
  explicit GatewayDdsIo(hil::dds::Process& process);
  ~GatewayDdsIo() override;
  GatewayDdsIo(const GatewayDdsIo&) = delete;
  GatewayDdsIo& operator=(const GatewayDdsIo&) = delete;

  bool await_command_writer(std::chrono::milliseconds timeout) override;
  bool take_command(CommandSample& command, std::chrono::milliseconds timeout) override;
  uint64_t drop_queued_commands() override;
  std::optional<std::string> participant_rejected() override { return rejections_.poll(process_.participant()); }
  CanBus& open_bus(const std::vector<std::string>& interfaces, int min_txqueuelen) override;
  void open_outputs() override;
  void publish_state(const StateSample& state) override;
  void publish_health(const HealthReport& report) override;
  void report_started(const std::string& text) override { process_.report_started(health::kStarted, text); }
  int64_t now_ns() override;
  int64_t realtime_ns() override { return SocketCanTransport::realtime_now_ns(); }
  bool stop_requested() override { return process_.stop_requested(); }
  std::optional<int64_t> command_clock_delta_min_ns() override { return commands_.min_clock_delta_ns(); }

  // The end: the health publisher flushed (it logs how many events it dropped), the writers acknowledged.
  void close();

  // Acceptance filters for the bus open_bus() opens (SocketCanTransport::Options::accept; empty: every frame).
  // actuator_gw sets master_accept_filters() (the protocol's COB-ID ranges) unless --all-can-ids.
  void set_accept_filters(std::vector<CanIdFilter> filters) { accept_ = std::move(filters); }

 private:
  using HealthPublisher = AsyncPublisher<hil::msg::HealthEvent>;
  hil::dds::Process& process_;
  std::vector<CanIdFilter> accept_;
  hil::dds::Reader<hil::msg::ActuatorCommand> commands_;
  hil::dds::RejectionWatch rejections_;
  std::unique_ptr<hil::dds::Writer<hil::msg::ActuatorState>> state_;
  std::unique_ptr<hil::dds::Writer<hil::msg::HealthEvent>> cylinder_health_;
  std::unique_ptr<HealthPublisher> health_;  // after the writers its sink uses: destroyed first
  std::unique_ptr<SocketCanTransport> bus_;
};

}  // namespace hil::can

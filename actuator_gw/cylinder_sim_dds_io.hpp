#pragma once
// CylinderSimIo over DDS (actuator_gw/cylinder_sim_loop.hpp): cylinder_sim's topics on the participant of a
// hil::dds::Process (idl/process_startup.hpp), or none (--no-dds).
//   in:  system/fault (FaultCommand); its reader's eventfd ends the bus's receive wait, so a fault command
//        is applied at once
//   out: system/health through the Process (source "cylinder_sim", stamped with the host's CLOCK_REALTIME;
//        "started" with stamp 0), logged there
// Without a Process (--no-dds): no fault commands, every event only logged, the stop signals installed here.
//
// Lifecycle: construct after the bus is open (the wake-up descriptor goes onto it); the loop runs; finish()
// reports kFinished with the summary (stamped with the host clock, as the process's other events) and
// flushes system/health (2 s).
#include <memory>
#include <optional>
#include <string>

#include "actuator_gw/cylinder_sim_loop.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/dds.hpp"
#include "idl/process_startup.hpp"

namespace hil::can {

class CylinderSimDdsIo final : public CylinderSimIo {
 public:
  // process: nullptr for --no-dds. Both must outlive the Io.
  CylinderSimDdsIo(hil::dds::Process* process, SocketCanTransport& bus);

  std::optional<FaultRequest> next_fault() override;
  void publish_health(const HealthReport& report) override;
  void report_started(const std::string& text) override;
  double now_s() override;
  bool stop_requested() override { return hil::dds::stop_requested(); }

  void finish(const CylinderSimSummary& summary);

 private:
  hil::dds::Process* process_;
  std::unique_ptr<hil::dds::Reader<hil::msg::FaultCommand>> faults_;
};

}  // namespace hil::can

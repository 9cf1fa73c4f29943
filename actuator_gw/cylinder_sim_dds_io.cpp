#include "actuator_gw/cylinder_sim_dds_io.hpp"

#include <time.h>

namespace hil::can {

CylinderSimDdsIo::CylinderSimDdsIo(hil::dds::Process* process, SocketCanTransport& bus) : process_(process) {
  if (!process_) {
    hil::dds::install_stop_signals();
    return;
  }
  faults_ = std::make_unique<hil::dds::Reader<hil::msg::FaultCommand>>(process_->participant(), hil::dds::topics::kFault);
  bus.add_wake_fd(faults_->data_available_fd());
}

std::optional<FaultRequest> CylinderSimDdsIo::next_fault() {
  hil::msg::FaultCommand cmd;
  if (!faults_ || !faults_->take(cmd)) return std::nullopt;
  return FaultRequest{cmd.target(), cmd.kind(), cmd.duration_s()};
}

void CylinderSimDdsIo::publish_health(const HealthReport& r) {
  const hil::msg::HealthEvent e =
      hil::dds::health_event(static_cast<uint64_t>(SocketCanTransport::realtime_now_ns()), "cylinder_sim",
                             static_cast<hil::msg::Severity>(r.severity), r.code, r.text, r.actuators);
  if (process_)
    process_->publish_health(e);  // written and logged
  else
    hil::dds::log_health(e);
}

void CylinderSimDdsIo::report_started(const std::string& text) {
  if (process_)
    process_->report_started(health::kStarted, text);
  else
    hil::dds::log_health(hil::dds::health_event(0, "cylinder_sim", hil::msg::SEVERITY_INFO, health::kStarted, text));
}

double CylinderSimDdsIo::now_s() {
  struct timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void CylinderSimDdsIo::finish(const CylinderSimSummary& summary) {
  const auto stamp = static_cast<uint64_t>(SocketCanTransport::realtime_now_ns());
  if (process_)
    process_->finish(stamp, health::kFinished, summary.to_json());  // system/health flushed
  else
    hil::dds::log_health(hil::dds::health_event(stamp, "cylinder_sim", hil::msg::SEVERITY_INFO, health::kFinished,
                                                summary.to_json()));
}

}  // namespace hil::can

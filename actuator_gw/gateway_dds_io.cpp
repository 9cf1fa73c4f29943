#include "actuator_gw/gateway_dds_io.hpp"

#include <time.h>

#include <stdexcept>

#include <spdlog/spdlog.h>

namespace hil::can {

namespace {

CommandSample to_sample(const hil::msg::ActuatorCommand& c) {
  CommandSample s;
  s.stamp_ns = c.stamp_ns();
  s.seq = c.seq();
  s.force_N = c.force_N();
  s.valid_until_ns = c.valid_until_ns();
  s.plan_force_N = c.plan_force_N();
  s.plan_step_ns = c.plan_step_ns();
  return s;
}

}  // namespace

GatewayDdsIo::GatewayDdsIo(hil::dds::Process& process)
    : process_(process), commands_(process.participant(), hil::dds::topics::kCommand) {}

GatewayDdsIo::~GatewayDdsIo() = default;

bool GatewayDdsIo::await_command_writer(std::chrono::milliseconds timeout) {
  return process_.wait_until([&] { return commands_.matched() >= 1; }, timeout) == hil::dds::Process::Wait::kReady;
}

bool GatewayDdsIo::take_command(CommandSample& command, std::chrono::milliseconds timeout) {
  hil::msg::ActuatorCommand c;
  if (!(timeout.count() > 0 ? commands_.take(c, timeout) : commands_.take(c))) return false;
  command = to_sample(c);
  command.source_realtime_ns = commands_.last_source_ns();
  command.reception_realtime_ns = commands_.last_reception_ns();
  return true;
}

uint64_t GatewayDdsIo::drop_queued_commands() {
  uint64_t n = 0;
  hil::msg::ActuatorCommand stale;
  while (commands_.take(stale)) ++n;
  return n;
}

CanBus& GatewayDdsIo::open_bus(const std::vector<std::string>& interfaces, int min_txqueuelen) {
  if (bus_) throw std::logic_error("GatewayDdsIo::open_bus: the bus is open already");
  SocketCanTransport::Options options;
  options.min_txqueuelen = min_txqueuelen;
  options.accept = accept_;
  bus_ = std::make_unique<SocketCanTransport>(interfaces, options);
  bus_->add_wake_fd(commands_.data_available_fd());
  return *bus_;
}

void GatewayDdsIo::open_outputs() {
  if (state_) return;
  state_ = std::make_unique<hil::dds::Writer<hil::msg::ActuatorState>>(process_.participant(),
                                                                        hil::dds::topics::kActuatorState);
  cylinder_health_ = std::make_unique<hil::dds::Writer<hil::msg::HealthEvent>>(process_.participant(),
                                                                               hil::dds::topics::kActuatorHealth);
  // Every event to system/health through the Process (which also logs it, on the publisher's thread); one
  // that names cylinders (HealthEvent::actuators) also to actuators/health.
  health_ = std::make_unique<HealthPublisher>([this](const hil::msg::HealthEvent& e) {
    process_.publish_health(e);
    if (!e.actuators().empty()) cylinder_health_->write(e);
  });
}

void GatewayDdsIo::publish_state(const StateSample& s) {
  hil::msg::ActuatorState m;
  m.stamp_ns(s.stamp_ns);
  m.seq(s.seq);
  m.force_N(s.force_N);
  m.stroke_m(s.stroke_m);
  m.status(s.status);
  state_->write(m);
}

void GatewayDdsIo::publish_health(const HealthReport& r) {
  const hil::msg::HealthEvent e =
      hil::dds::health_event(static_cast<uint64_t>(realtime_ns()), "actuator_gw",
                             static_cast<hil::msg::Severity>(r.severity), r.code, r.text, r.actuators);
  if (!health_ || !health_->post(e)) hil::dds::log_health(e);  // logged when published; a dropped one here
}

int64_t GatewayDdsIo::now_ns() {
  struct timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void GatewayDdsIo::close() {
  if (!health_) return;
  health_->flush(std::chrono::milliseconds(2000));
  if (health_->dropped() > 0)
    spdlog::warn("{} health events dropped (queue full: system/health writer blocked)", health_->dropped());
  cylinder_health_->wait_for_acknowledgments(std::chrono::milliseconds(500));
  state_->wait_for_acknowledgments(std::chrono::milliseconds(500));
}

}  // namespace hil::can

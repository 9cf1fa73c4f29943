#include "idl/process_startup.hpp"

#include <csignal>
#include <cstdio>
#include <exception>
#include <utility>

#include <spdlog/spdlog.h>

#include "idl/sample_checks.hpp"

namespace hil::dds {

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_stop_signal(int) { g_stop = 1; }
}  // namespace

void install_stop_signals() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

bool stop_requested() { return g_stop != 0; }

Process::Process(std::string name, const ProcessOptions& options)
    : name_(std::move(name)), dds_rt_priority_(options.dds_rt_priority) {
  install_stop_signals();
  hil::rt::enter_realtime_logged(options.rt_priority);
  ParticipantOptions popt;
  popt.profiles_file = options.profiles_file;
  participant_ = std::make_unique<Participant>(name_, popt);
  health_ = std::make_unique<HealthReporter>(*participant_, name_);
}

void Process::report_started(uint32_t code, const std::string& text) {
  health_->report(0, hil::msg::SEVERITY_INFO, code, text);
  if (dds_rt_priority_ < 0) return;
  std::string error;
  const int n = hil::rt::set_other_threads_priority(dds_rt_priority_, &error);
  const std::string what = dds_rt_priority_ > 0 ? "SCHED_FIFO priority " + std::to_string(dds_rt_priority_)
                                                : std::string("normal scheduling");
  if (n >= 0) spdlog::info("real time: {} other threads (DDS) at {}, the loop's thread as it was", n, what);
  else spdlog::warn("real time: --dds-rt-priority {}: {}: the other threads keep their scheduling", dds_rt_priority_, error);
}

void Process::publish_health(const hil::msg::HealthEvent& e) {
  health_->report(e.stamp_ns(), e.severity(), e.code(), e.text(), e.actuators());
}

void Process::publish_model_info(const hil::msg::ModelInfo& info) {
  if (!model_info_) model_info_ = std::make_unique<Writer<hil::msg::ModelInfo>>(*participant_, topics::kModelInfo);
  model_info_->write(info);
  spdlog::info("{}: model/info: building hash {}, matrix hash {}", name_, info.building_hash(), info.matrix_hash());
}

Process::Wait Process::wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout) const {
  bool is_ready = false;
  detail::wait_until([&] { return (is_ready = ready()) || stop_requested(); }, timeout);
  if (is_ready) return Wait::kReady;
  return stop_requested() ? Wait::kStopped : Wait::kTimedOut;
}

int Process::stop_on_model_mismatch(uint32_t code, const std::string& why, int exit_code) {
  health_->report(0, hil::msg::SEVERITY_FATAL, code, why + "; " + name_ + " stops");
  health_->flush(std::chrono::seconds(2));
  return exit_code;
}

void Process::finish(uint64_t stamp_ns, uint32_t code, const std::string& summary_json, bool print_json,
                     const std::string& event_prefix) {
  health_->report(stamp_ns, hil::msg::SEVERITY_INFO, code, event_prefix + summary_json);
  finish_without_event(summary_json, print_json);
}

void Process::finish_without_event(const std::string& summary_json, bool print_json, std::chrono::milliseconds timeout) {
  health_->flush(timeout);
  if (print_json) print_json_line(summary_json);
}

void print_json_line(const std::string& json) {
  std::printf("%s\n", json.c_str());
  std::fflush(stdout);
}

ModelInfoWatch::ModelInfoWatch(Process& process, ModelExpectation expected)
    : name_(process.name()), expected_(std::move(expected)), reader_(process.participant(), topics::kModelInfo) {}

std::optional<std::string> ModelInfoWatch::poll() {
  if (checked_) return std::nullopt;
  hil::msg::ModelInfo info;
  if (!reader_.take(info)) return std::nullopt;
  checked_ = true;
  if (auto why = check_model_info_matches(info, expected_.matrix_hash, expected_.n_state, expected_.n_actuators,
                                          expected_.n_sensors))
    return why;
  spdlog::info("{}: model/info matches this model (matrix hash {})", name_, expected_.matrix_hash);
  return std::nullopt;
}

int run_process(const std::string& name, const std::function<int()>& body) {
  try {
    return body();
  } catch (const hil::InputError& e) {  // a bad building file or input value: what and where
    spdlog::error("{}: {}", name, e.what());
    return hil::exit_code::kUsage;
  } catch (const std::exception& e) {
    spdlog::error("{}: {}", name, e.what());
    return hil::exit_code::kFailure;
  }
}

void print_topics(const std::vector<std::string_view>& subscribes, const std::vector<std::string_view>& publishes) {
  for (const auto t : subscribes) std::printf("subscribes %.*s\n", static_cast<int>(t.size()), t.data());
  for (const auto t : publishes) std::printf("publishes %.*s\n", static_cast<int>(t.size()), t.data());
}

}  // namespace hil::dds

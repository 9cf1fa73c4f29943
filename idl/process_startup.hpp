#pragma once
// The start-up and the end of a process of the loop, one way for all (plant_sim, estimator, mpc, actuator_gw,
// cylinder_sim; docs/architecture.md, "One start-up for every process"): the log set-up (idl/logging.hpp),
// stop signals, real-time scheduling, the DDS participant and its health reporter, the "started" event, the
// start-up waits (readers of an output, or any condition) that a stop signal ends, the plant's model/info
// (published by plant_sim, checked by the estimator and the mpc), the fatal stop on a model mismatch, the
// summary event and the JSON last line at the end, and the top-level error handling of main. Library
// hil_process_startup.
//
//   int main(int argc, char** argv) {
//     hil::init_logging("estimator");                           // stderr, SPDLOG_LEVEL
//     CLI::App app{"estimator: ..."};
//     hil::dds::ProcessOptions process_options;                 // --rt-priority (and --dds-profiles)
//     hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
//     hil::dds::ReaderWait reader_wait{.health_code = kHealthReadersMissing};
//     hil::dds::add_reader_wait_options(app, reader_wait, "--wait-estimate-readers", ...);  // reader_wait_cli.hpp
//     if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;   // idl/cli_parse.hpp: --version, exit 2
//     return hil::dds::run_process("estimator", [&] {             // an exception: logged, exit code 1 (2: input)
//       ... load the model ...
//       hil::dds::Process process("estimator", process_options); // signals, SCHED_FIFO, participant, health
//       hil::dds::ModelInfoWatch model_info(process, {matrix_hash, n_state, n_actuators, n_sensors});
//       hil::dds::Writer<hil::msg::StateEstimate> out(process.participant(), hil::dds::topics::kEstimate);
//       process.report_started(kHealthStarted, "mhe on 'paper-6storey': ...");
//       process.await_readers(out, reader_wait);
//       while (!process.stop_requested()) {
//         if (auto why = model_info.poll())
//           return process.stop_on_model_mismatch(kHealthModelMismatch, *why, kExitModelMismatch);
//         ...
//       }
//       out.wait_for_acknowledgments(std::chrono::seconds(2));
//       process.finish(0, kHealthFinished, summary_json, print_json);
//       return 0;
//     });
//   }
//
// A process whose logic is a loop behind an I/O interface (plant_sim's PlantLoop, the estimator's
// EstimatorLoop, the mpc's MpcLoop) keeps the pieces in its DDS implementation of that interface: the
// interface's health port writes through Process::publish_health() (or Process::health()), its stop port
// reads Process::stop_requested(), its model/info port is ModelInfoWatch::poll(). A process whose health
// goes out from a thread of its own (actuator_gw's AsyncPublisher, actuator_gw/async_publisher.hpp) gives
// that thread Process::publish_health as its sink.
//
// Codes and exit codes come from the registry (idl/registry.hpp) through each process's own header.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/dds.hpp"
#include "idl/logging.hpp"
#include "idl/realtime.hpp"

namespace hil::dds {

// SIGINT and SIGTERM set a flag that stop_requested() reads (async-signal-safe). Process's constructor
// installs them; a main without a Process may call install_stop_signals() itself.
void install_stop_signals();
bool stop_requested();

// The options every process has: --rt-priority, and (with_profiles) --dds-profiles.
struct ProcessOptions {
  int rt_priority = 0;        // 0: normal scheduling (idl/realtime.hpp)
  int dds_rt_priority = -1;   // the other threads once the loop starts (Process::report_started); -1: inherit
  std::string profiles_file;  // empty: ParticipantOptions' default (HIL_DDS_PROFILES, deploy/dds/profiles.xml)
};
inline void add_process_options(CLI::App& app, ProcessOptions& options, bool with_profiles) {
  if (with_profiles)
    app.add_option("--dds-profiles", options.profiles_file,
                   "QoS profiles file (default: HIL_DDS_PROFILES, deploy/dds/profiles.xml)");
  app.add_option("--rt-priority", options.rt_priority, hil::rt::kHelp)->check(CLI::Range(0, 99))->capture_default_str();
  app.add_option("--dds-rt-priority", options.dds_rt_priority, hil::rt::kDdsHelp)
      ->check(CLI::Range(-1, 99))
      ->capture_default_str();
}

// One process on DDS. Construction, in this order: the stop signals, SCHED_FIFO at options.rt_priority (logged;
// before the participant so that the DDS threads inherit it), the participant `name` with the profiles file,
// and the HealthReporter (source `name`) on system/health. Not copyable; lives for the whole run.
class Process final {
 public:
  Process(std::string name, const ProcessOptions& options);
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  const std::string& name() const { return name_; }
  Participant& participant() { return *participant_; }
  HealthReporter& health() { return *health_; }
  bool stop_requested() const { return hil::dds::stop_requested(); }

  // The INFO event of the start (stamp 0): what runs, on which model, with which options. Every loop calls it
  // just before its first iteration, so this is also where --dds-rt-priority (>= 0) moves every other thread
  // of the process (Fast DDS's, made by now) to that priority, the caller's thread keeping --rt-priority
  // (hil::rt::set_other_threads_priority; logged, a failure as a warning).
  void report_started(uint32_t code, const std::string& text);
  // A pre-built event (hil::dds::health_event, a loop's health port) on system/health, logged as
  // HealthReporter::report logs it. Its source should be this process's name.
  void publish_health(const hil::msg::HealthEvent& event);
  // plant_sim: the model's identity on model/info (transient local: a reader that comes later still gets
  // it), logged with its hashes. The writer lives as long as the Process.
  void publish_model_info(const hil::msg::ModelInfo& info);
  // The start-up reader wait (idl/dds.hpp await_readers) with this process's health reporter.
  template <class T>
  bool await_readers(const Writer<T>& writer, const ReaderWait& wait) {
    return hil::dds::await_readers(writer, wait, *health_);
  }
  // A start-up wait that a stop signal ends: polls `ready` (every 5 ms) until it holds, `timeout` passes
  // or stop_requested(). kReady also when `ready` and the stop come together.
  enum class Wait { kReady, kTimedOut, kStopped };
  Wait wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout) const;
  // The plant's model/info differs (ModelInfoWatch::poll): a FATAL `code` event "<why>; <name> stops", the
  // health flushed (2 s); returns exit_code for main to return.
  int stop_on_model_mismatch(uint32_t code, const std::string& why, int exit_code);
  // The end of a run: the INFO `code` event carrying `summary_json` at `stamp_ns`, the health flushed (2 s),
  // then (print_json) the JSON as the last line of stdout. Flush the process's data writers before.
  // `event_prefix` goes before the JSON in the event's text (plant_sim: "plant_sim finished: ", which
  // deploy/launcher/hil/report.py finds in plant_sim's log).
  void finish(uint64_t stamp_ns, uint32_t code, const std::string& summary_json, bool print_json = false,
              const std::string& event_prefix = "");
  // The end of a process that has no summary code in the registry (actuator_gw, cylinder_sim): the health
  // flushed (`timeout`), then (print_json) the JSON as the last line of stdout.
  void finish_without_event(const std::string& summary_json, bool print_json,
                            std::chrono::milliseconds timeout = std::chrono::seconds(2));
  // Waits until the matched readers have every health event; false on timeout.
  bool flush_health(std::chrono::milliseconds timeout = std::chrono::seconds(2)) const { return health_->flush(timeout); }

 private:
  std::string name_;
  int dds_rt_priority_ = -1;
  std::unique_ptr<Participant> participant_;
  std::unique_ptr<HealthReporter> health_;
  std::unique_ptr<Writer<hil::msg::ModelInfo>> model_info_;
};

// The result line: `json` and a newline on stdout, flushed (logs go to stderr, idl/logging.hpp).
void print_json_line(const std::string& json);

// What a process's own model says of itself, to compare with the plant's model/info
// (idl/sample_checks.hpp, check_model_info_matches; n_sensors < 0: not compared).
struct ModelExpectation {
  std::string matrix_hash;
  std::size_t n_state = 0;
  std::size_t n_actuators = 0;
  long n_sensors = -1;
};

// The reader of model/info (transient local: it arrives whenever plant_sim runs) and its verdict. poll() takes
// without waiting; the first sample decides: a match is logged ("<name>: model/info matches this model (matrix
// hash H)") and poll() returns nothing, a mismatch returns its text once. After the first sample poll() reads
// nothing more.
class ModelInfoWatch final {
 public:
  ModelInfoWatch(Process& process, ModelExpectation expected);
  std::optional<std::string> poll();
  bool checked() const { return checked_; }

 private:
  std::string name_;
  ModelExpectation expected_;
  Reader<hil::msg::ModelInfo> reader_;
  bool checked_ = false;
};

// Runs main's body: its return value is the exit code; an exception is logged as "<name>: <what>" and gives
// exit code 2 (usage) for a hil::InputError (a bad building file, ...), else 1 (idl/registry.hpp).
int run_process(const std::string& name, const std::function<int()>& body);

// --list-topics: "subscribes T" and "publishes T" lines on stdout, in the order given.
void print_topics(const std::vector<std::string_view>& subscribes, const std::vector<std::string_view>& publishes);

}  // namespace hil::dds

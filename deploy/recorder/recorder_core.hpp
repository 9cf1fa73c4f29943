#pragma once
// hil-recorder's logic as a library (deploy/recorder/recorder_main.cpp wires it to DDS, stdin and stdout;
// docs/recorder.md, "Keeping up"). Two sides, two threads:
//   - the reader side (TakeLoop, its own thread): wakes when a DDS reader has data (DataAvailableSignal) and
//     takes every sample at once into a SampleQueue, stamped with the recorder's wall clock at reception, so that
//     DDS's histories empty promptly whatever the HDF5 side is doing (a flush, a slow disk);
//   - the writer side (the main thread): pops the queue in order and turns each sample into a row of the record
//     (RowWriter), flushes the file every flush period, answers the launcher's commands (Command).
// The queue is bounded (bytes); a sample that does not fit is dropped and counted per topic: the status reports
// the drops with what DDS itself rejected ("lost": {"rejected": ...}), never silently.
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <variant>
#include <vector>

#include "deploy/recorder/record_file.hpp"
#include "idl/hil_types.h"

namespace hil::record {

// Every topic and column of the record, with units (docs/recorder.md, "The record (HDF5)").
std::vector<TopicSpec> record_topics();

// What --building gives the record: the names of the DOFs and of the state, the sensors' units.
struct BuildingNames {
  std::string file_hash;
  std::vector<std::string> dofs, state, sensor_units;
};
BuildingNames building_names(const std::string& path);  // throws on a bad building file

// One sample of any recorded topic, with the recorder's wall clock (s since its start) when it was taken.
using Message = std::variant<msg::ModelInfo, msg::SensorFrame, msg::PlantTruth, msg::StateEstimate,
                             msg::ActuatorCommand, msg::ActuatorState, msg::MpcDiagnostics, msg::HealthEvent,
                             msg::FaultCommand>;
struct Taken {
  Message message;
  double wall_s = 0.0;
};
// The topic a message is recorded under ("plant/sensors", ...).
std::string_view topic_of(const Message& m);
// What a message holds in memory, about (its vectors' payload and a fixed overhead): the queue's measure.
std::size_t approx_bytes(const Message& m);

// A bounded FIFO of taken samples between the reader thread and the writer (any threads). push() refuses a
// sample that would take the queue past its capacity (bytes): it is counted as dropped for its topic.
class SampleQueue final {
 public:
  explicit SampleQueue(std::size_t capacity_bytes);
  bool push(Taken&& sample);
  // Moves every queued sample, oldest first, to the end of out; returns how many.
  std::size_t pop_all(std::vector<Taken>& out);
  // Samples of that topic the queue refused so far.
  std::int64_t dropped(std::string_view topic) const;
  std::map<std::string, std::int64_t, std::less<>> dropped_all() const;
  std::size_t bytes() const;
  std::size_t high_water_bytes() const;  // the most the queue held
  std::size_t capacity_bytes() const { return capacity_; }

 private:
  mutable std::mutex mutex_;
  std::deque<std::pair<Taken, std::size_t>> items_;
  std::size_t capacity_, bytes_ = 0, high_water_ = 0;
  std::map<std::string, std::int64_t, std::less<>> dropped_;
};

// The reader side's thread: calls take_pass() (which takes every sample available now into the queue) at once,
// then again whenever one of wake_fds is readable (each is read, 8 bytes, to clear it: eventfds such as
// hil::dds::Reader::data_available_fd()) or poll_ms has passed. take_pass runs on this thread only.
class TakeLoop final {
 public:
  TakeLoop(std::function<void()> take_pass, std::vector<int> wake_fds, int poll_ms = 20);
  ~TakeLoop();  // stop()
  TakeLoop(const TakeLoop&) = delete;
  TakeLoop& operator=(const TakeLoop&) = delete;
  void start();
  // Returns once a whole take pass that began after this call has ended: every sample DDS had delivered when
  // sync() was called is in the queue. Runs the pass itself when the thread is not running.
  void sync();
  // One last pass (what DDS delivered until now goes into the queue), then the thread ends. Idempotent.
  void stop();
  std::uint64_t passes() const;

 private:
  void run();
  std::function<void()> take_pass_;
  std::vector<int> wake_fds_;
  int poll_ms_;
  int wake_fd_ = -1;  // our own eventfd: sync() and stop() wake the thread
  std::thread thread_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::uint64_t requested_ = 0, done_ = 0, passes_ = 0;
  bool stop_ = false, running_ = false;
};

// The writer side: turns taken samples into rows of the record, and keeps what the status and the progress line
// say (the newest simulation time and energy on plant/truth).
class RowWriter final {
 public:
  RowWriter(RecordFile& file, BuildingNames names, std::string building_file);
  void write(const Taken& sample);
  // Pops every queued sample and writes it; returns how many.
  std::size_t write_all(SampleQueue& queue);
  double sim_time_s() const { return sim_time_s_; }
  double energy_J() const { return energy_J_; }
  double initial_energy_J() const { return initial_energy_J_; }
  std::uint64_t last_stamp_ns() const { return last_stamp_ns_; }

 private:
  void row(const msg::ModelInfo& m, double w);
  void row(const msg::SensorFrame& m, double w);
  void row(const msg::PlantTruth& m, double w);
  void row(const msg::StateEstimate& m, double w);
  void row(const msg::ActuatorCommand& m, double w);
  void row(const msg::ActuatorState& m, double w);
  void row(const msg::MpcDiagnostics& m, double w);
  void row(const msg::HealthEvent& m, double w);
  void row(const msg::FaultCommand& m, double w);
  RecordFile& file_;
  BuildingNames names_;
  std::string building_file_;
  std::vector<Taken> batch_;
  double sim_time_s_ = 0.0, energy_J_ = 0.0, initial_energy_J_ = -1.0;
  std::uint64_t last_stamp_ns_ = 0;
};

// One command line of the launcher's protocol (stdin), parsed: what the recorder must do. `now_stamp_ns` is the
// newest plant/truth stamp (a "fault" and a "health" are stamped with it).
struct Command {
  enum class Kind { kNone, kStatus, kFault, kHealth, kStop, kError } kind = Kind::kNone;
  msg::FaultCommand fault;   // kFault
  msg::HealthEvent health;   // kHealth
  std::string name;          // the command's word ("fault_at", ...)
  std::string error;         // kError: the answer's text
};
// Commands that publish need the newest stamp: call needs_sync(line) first, sync the readers, then parse.
bool needs_sync(std::string_view line);
Command parse_command(const std::string& line, std::uint64_t now_stamp_ns);

// Splits what stdin gives into lines.
class LineBuffer final {
 public:
  void append(const char* data, std::size_t n) { pending_.append(data, n); }
  std::optional<std::string> next();  // the next whole line (without '\n'), if any

 private:
  std::string pending_;
};

}  // namespace hil::record

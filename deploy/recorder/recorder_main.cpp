// hil-recorder: subscribes to every topic of the testbench and streams them into one HDF5 file as the run goes
// (deploy/recorder/record_file.hpp; docs/recorder.md): the samples of each --flush-period-s (at most 1 s) are
// appended and the file flushed, so a crash of any process, the recorder included, loses at most that period.
// Also the launcher's bridge into DDS. Control protocol on stdin, one command per line:
//   status                              -> one JSON line on stdout: matched writers and rows per topic, sim time
//   fault TARGET KIND DURATION_S [P...] -> publishes a FaultCommand on system/fault, stamped with the last
//                                          simulation time seen on plant/truth (a target applies it on arrival)
//   fault_at T_S TARGET KIND DURATION_S [P...]
//                                       -> the same, stamped T_S (simulation time, s): a target that honours
//                                          stamps (plant_sim) begins the fault at T_S exactly
//   health SOURCE SEVERITY CODE TEXT... -> publishes a HealthEvent on system/health (SEVERITY 0..3)
//   stop                                -> flushes and closes the record, prints {"written": PATH}, exits 0
// SIGINT/SIGTERM and end of stdin also close the record and exit. Logs and a progress line every
// --progress-period-s wall seconds (simulation time, real-time factor, energy left) go to stderr; stdout carries
// only the protocol's JSON answers. --building names the run's building file: the record then has the names of
// the DOFs and the state and the sensors' units (model_info), when the building's hash is the one plant_sim
// publishes on model/info. --scenario puts the scenario file's text into the record.
// Two threads (deploy/recorder/recorder_core.hpp; docs/recorder.md, "Keeping up"): the readers' thread takes
// every sample as DDS delivers it into a bounded queue (--queue-mib; what it drops is reported as rejected),
// this one writes the rows, flushes the file and answers the commands.
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "deploy/recorder/record_file.hpp"
#include "deploy/recorder/recorder_core.hpp"
#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"
#include "idl/logging.hpp"
#include "idl/process_startup.hpp"
#include "idl/reader_profiles.hpp"
#include "idl/version.hpp"

#ifndef HIL_PACKAGE_VERSIONS
#define HIL_PACKAGE_VERSIONS "unknown"
#endif

namespace {
namespace t = hil::dds::topics;
namespace rec = hil::record;
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// One answer on stdout: a JSON line (idl/json.hpp), flushed at once (the launcher waits for it).
void answer(const hil::Json& j) { std::cout << hil::json::dump(j) << std::endl; }

std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw hil::InputError("hil-recorder: cannot read --scenario '" + path + "'");
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return buf;
}

// The recorder's DDS readers, one per recorded topic: take() runs on the TakeLoop's thread only.
struct Readers {
  explicit Readers(hil::dds::Participant& p)
      : info(p, t::kModelInfo), sensors(p, t::kSensors), truth(p, t::kTruth), est(p, t::kEstimate),
        cmd(p, t::kCommand), act(p, t::kActuatorState), diag(p, t::kMpcDiagnostics), health(p, t::kHealth),
        fault(p, t::kFault) {}
  template <class F>
  void each(F&& f) {
    f(info), f(sensors), f(truth), f(est), f(cmd), f(act), f(diag), f(health), f(fault);
  }
  hil::dds::Reader<hil::msg::ModelInfo> info;
  hil::dds::Reader<hil::msg::SensorFrame> sensors;
  hil::dds::Reader<hil::msg::PlantTruth> truth;
  hil::dds::Reader<hil::msg::StateEstimate> est;
  hil::dds::Reader<hil::msg::ActuatorCommand> cmd;
  hil::dds::Reader<hil::msg::ActuatorState> act;
  hil::dds::Reader<hil::msg::MpcDiagnostics> diag;
  hil::dds::Reader<hil::msg::HealthEvent> health;
  hil::dds::Reader<hil::msg::FaultCommand> fault;
};

template <class T, class Clock>
void take_all(hil::dds::Reader<T>& reader, rec::SampleQueue& queue, const Clock& wall) {
  T sample;
  while (reader.take(sample)) queue.push({std::move(sample), wall()});
}

// Each reader's topic, its matched writers (our own writers not counted) and what never reached the record:
// DDS's losses and, added to its rejected, the samples the recorder's queue dropped.
struct ReaderStatus {
  std::string topic;
  int matched;
  hil::dds::ReaderLoss loss;
  std::int64_t dropped;
};
std::vector<ReaderStatus> reader_status(Readers& r, const rec::SampleQueue& queue) {
  std::vector<ReaderStatus> out;
  r.each([&](auto& reader) {
    const std::string topic = reader.topic_name();
    const int own = (topic == t::kHealth || topic == t::kFault) ? 1 : 0;  // our own writers
    out.push_back({topic, reader.matched() - own, reader.loss(), queue.dropped(topic)});
  });
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hil-recorder: stream every topic into an HDF5 record; the launcher's DDS bridge"};
  std::string out;
  double progress_period_s = 1.0;
  double flush_period_s = 0.5;
  std::string profiles, building, scenario;
  app.add_option("--out", out, "HDF5 record to write (replaced), e.g. record.h5")->required();
  app.add_option("--flush-period-s", flush_period_s,
                 "wall seconds between flushes of the record: at most what a crash loses (0.01..1)")
      ->check(CLI::Range(0.01, 1.0))->capture_default_str();
  int deflate_level = 0;
  app.add_option("--deflate-level", deflate_level,
                 "compress the record's chunks with deflate at this level (1..9; 0: none); docs/recorder.md")
      ->check(CLI::Range(0, 9))->capture_default_str();
  app.add_option("--progress-period-s", progress_period_s, "wall seconds between progress lines (0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--dds-profiles", profiles, "QoS profiles file (default: HIL_DDS_PROFILES, deploy/dds/profiles.xml)");
  app.add_option("--building", building, "the run's building file: DOF and state names, sensor units")
      ->check(CLI::ExistingFile);
  app.add_option("--scenario", scenario, "the run's scenario file: its text goes into the record")
      ->check(CLI::ExistingFile);
  double queue_mib = 256;
  app.add_option("--queue-mib", queue_mib,
                 "bound of the queue between the DDS readers' thread and the HDF5 writer (MiB); a sample beyond it "
                 "is dropped and reported (status lost/rejected; docs/recorder.md)")
      ->check(CLI::Range(1.0, 65536.0))->capture_default_str();
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  hil::init_logging("hil-recorder");  // logs on stderr: stdout is the control protocol's JSON answers
  ::signal(SIGINT, on_signal);
  ::signal(SIGTERM, on_signal);
  ::signal(SIGPIPE, SIG_IGN);

  return hil::dds::run_process("hil-recorder", [&]() -> int {
    rec::BuildingNames names;
    if (!building.empty()) names = rec::building_names(building);  // a bad file: exit 2 before anything starts
    std::vector<std::pair<std::string, std::string>> attributes = {
        {"format", "hil-record 1 (docs/recorder.md)"},
        {"program", hil::version_line("hil-recorder")},
        {"project_version", hil::project_version()},
        {"commit", hil::project_commit()},
        {"package_versions", HIL_PACKAGE_VERSIONS},
        {"created_utc", utc_now()},
        {"flush_period_s", std::to_string(flush_period_s)},
        {"building_file", building},
        {"building_file_hash", names.file_hash},
        {"scenario_file", scenario},
        {"scenario", scenario.empty() ? std::string() : read_text_file(scenario)},
    };
    hil::dds::ParticipantOptions opt;
    opt.profiles_file = profiles;
    hil::dds::set_reader_profile_prefix("hil-recorder/");  // deeper histories (deploy/dds/profiles.xml)
    hil::dds::Participant p("hil-recorder", opt);
    Readers readers(p);
    hil::dds::Writer<hil::msg::FaultCommand> w_fault(p, t::kFault);
    hil::dds::Writer<hil::msg::HealthEvent> w_health(p, t::kHealth);

    rec::RecordFile record(out, rec::record_topics(), attributes, deflate_level);
    spdlog::info("hil-recorder: recording into {} (flushed every {} s)", out, flush_period_s);
    const auto t0 = std::chrono::steady_clock::now();
    auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

    // The reader side: its own thread takes every sample as DDS delivers it into the bounded queue.
    rec::SampleQueue queue(static_cast<std::size_t>(queue_mib * 1024 * 1024));
    std::vector<int> fds;
    readers.each([&](auto& r) { fds.push_back(r.data_available_fd()); });
    rec::TakeLoop taker([&] { readers.each([&](auto& r) { take_all(r, queue, wall); }); }, fds);
    taker.start();
    rec::RowWriter rows(record, names, building);

    auto status_json = [&] {  // numbers at 6 significant digits (the launcher reads wall_s, matched and rows)
      hil::Json j;
      j["sim_time_s"] = hil::json::significant(rows.sim_time_s(), 6);
      j["energy_J"] = hil::json::significant(rows.energy_J(), 6);
      j["wall_s"] = hil::json::significant(wall(), 6);
      // lost: samples that will never reach the record, per topic with any (the launcher puts them beside
      // record_complete): DDS's lost (a writer's GAP) and rejected (this reader's limits, and the queue's).
      j["matched"] = hil::Json::object();
      j["lost"] = hil::Json::object();
      for (const ReaderStatus& r : reader_status(readers, queue)) {
        j["matched"][r.topic] = r.matched;
        const std::int64_t rejected = r.loss.rejected + r.dropped;
        if (r.loss.lost + rejected > 0) j["lost"][r.topic] = {{"lost", r.loss.lost}, {"rejected", rejected}};
      }
      j["rows"] = hil::Json::object();
      for (const rec::TopicSpec& spec : rec::record_topics()) {  // the topics that have rows
        const size_t n = record.topic(spec.key).rows();
        if (n > 0) j["rows"][spec.key] = n;
      }
      return j;
    };
    auto finish = [&] {  // what DDS delivered until now, and all that is queued, goes into the record
      taker.stop();
      rows.write_all(queue);
      for (const ReaderStatus& r : reader_status(readers, queue))
        if (r.loss.lost + r.loss.rejected + r.dropped > 0)
          spdlog::warn("hil-recorder: {}: {} sample(s) never reached the record ({} lost, {} rejected by DDS, {} "
                       "dropped by the recorder's queue)", r.topic, r.loss.lost + r.loss.rejected + r.dropped,
                       r.loss.lost, r.loss.rejected, r.dropped);
      spdlog::info("hil-recorder: the queue held at most {:.1f} MiB (bound {:.0f} MiB)",
                   static_cast<double>(queue.high_water_bytes()) / (1024.0 * 1024.0), queue_mib);
      record.close();
      answer({{"written", out}});
      return 0;
    };

    rec::LineBuffer input;
    double next_progress = progress_period_s;
    double next_flush = flush_period_s;
    bool stdin_open = true;
    while (!g_stop) {
      rows.write_all(queue);
      if (wall() >= next_flush) {  // what a crash may lose: the rows since the last flush
        record.flush();
        next_flush = wall() + flush_period_s;
      }
      if (progress_period_s > 0 && wall() >= next_progress) {
        next_progress += progress_period_s;
        const double rtf = wall() > 0 ? rows.sim_time_s() / wall() : 0.0;
        const double e0 = rows.initial_energy_J();
        std::fprintf(stderr, "[recorder] sim t = %.3f s | real-time factor %.2f | energy %.1f J (%.1f %% of initial) | truth rows %zu\n",
                     rows.sim_time_s(), rtf, rows.energy_J(), e0 > 0 ? 100.0 * rows.energy_J() / e0 : 0.0,
                     record.topic(t::kTruth).rows());
      }
      if (!stdin_open) { std::this_thread::sleep_for(std::chrono::milliseconds(2)); continue; }
      pollfd pfd{0, POLLIN, 0};
      if (::poll(&pfd, 1, 2) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::read(0, buf, sizeof buf);
      if (n <= 0) { stdin_open = false; continue; }  // no controller: record until a signal
      input.append(buf, static_cast<size_t>(n));
      while (auto line = input.next()) {
        if (rec::needs_sync(*line)) {  // the answer sees every sample delivered until now ("now" for a fault)
          taker.sync();
          rows.write_all(queue);
        }
        const rec::Command c = rec::parse_command(*line, rows.last_stamp_ns());
        switch (c.kind) {
          case rec::Command::Kind::kNone: break;
          case rec::Command::Kind::kStatus: answer(status_json()); break;
          case rec::Command::Kind::kFault:
            w_fault.write(c.fault);
            answer({{"fault_sent", c.fault.target() + " " + c.fault.kind()}});
            break;
          case rec::Command::Kind::kHealth:
            w_health.write(c.health);
            answer({{"health_sent", true}});
            break;
          case rec::Command::Kind::kStop: return finish();
          case rec::Command::Kind::kError: answer({{"error", c.error}}); break;
        }
      }
    }
    return finish();
  });
}

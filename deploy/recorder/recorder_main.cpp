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
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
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
#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"
#include "idl/logging.hpp"
#include "idl/process_startup.hpp"
#include "idl/registry.hpp"
#include "idl/version.hpp"
#include "model/building.hpp"
#include "model/model_identity.hpp"

#ifndef HIL_PACKAGE_VERSIONS
#define HIL_PACKAGE_VERSIONS "unknown"
#endif

namespace {
namespace t = hil::dds::topics;
using hil::record::ColumnKind;
using hil::record::ColumnSpec;
using hil::record::TopicSpec;
using hil::record::TopicWriter;
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

constexpr const char* kStateUnits =
    "x = (p, q): momenta p (N s; N m s for rotations), then displacements q (m; rad for rotations) of the free "
    "DOFs, or modal coordinates for a reduced model; names in model_info/state_names";

// Every topic and column of the record, with units. SWMR: all of them exist from the start (rows grow).
std::vector<TopicSpec> record_topics() {
  const ColumnSpec t_s{"t_s", ColumnKind::kScalar, "s (simulation time of the sample's stamp)"};
  const ColumnSpec seq{"seq", ColumnKind::kScalar, "1"};
  const ColumnSpec wall_s{"wall_s", ColumnKind::kScalar, "s (recorder's wall clock since its start, at reception)"};
  auto scalar = [](const char* n, const char* u) { return ColumnSpec{n, ColumnKind::kScalar, u}; };
  auto vec = [](const char* n, const char* u) { return ColumnSpec{n, ColumnKind::kVector, u}; };
  auto text = [](const char* n, std::size_t size) { return ColumnSpec{n, ColumnKind::kText, "", size}; };
  auto texts = [](const char* n, const char* u, std::size_t size) { return ColumnSpec{n, ColumnKind::kTextVector, u, size}; };
  return {
      {std::string(t::kModelInfo),
       {text("building_name", 128), text("building_hash", 32), text("matrix_hash", 32), scalar("n_dof", "1"),
        scalar("n_state", "1"), scalar("n_actuators", "1"), scalar("n_sensors", "1"),
        texts("actuator_names", "", 64), vec("force_max_N", "N"), texts("sensor_names", "", 64),
        scalar("control_period_s", "s"), scalar("sensor_period_s", "s"),
        texts("dof_names", "node id and component (ux uy uz m; rx ry rz rad), from --building", 32),
        texts("state_names", "p or q and the DOF, in the order of x, from --building", 34),
        texts("sensor_units", "the unit of each sensor's value in plant_sensors/values, from --building", 8)}},
      {std::string(t::kSensors),
       {t_s, seq, wall_s, vec("values", "per sensor: model_info/sensor_units"), vec("valid", "1 (1 valid, 0 not)")}},
      {std::string(t::kTruth),
       {t_s, seq, wall_s, vec("x", kStateUnits), scalar("hamiltonian_J", "J"), scalar("supplied_J", "J"),
        scalar("dissipated_J", "J"), scalar("external_J", "J"), scalar("lateness_s", "s")}},
      {std::string(t::kEstimate),
       {t_s, seq, wall_s, vec("x", kStateUnits), vec("std_dev", "as x"), scalar("residual", "1"),
        scalar("solve_us", "us"), text("method", 32)}},
      {std::string(t::kCommand), {t_s, seq, wall_s, vec("force_N", "N"), scalar("valid_until_s", "s")}},
      {std::string(t::kActuatorState),
       {t_s, seq, wall_s, vec("force_N", "N"), vec("stroke_m", "m"),
        vec("status", "1 (status bits, idl/actuator_status.hpp)")}},
      {std::string(t::kMpcDiagnostics),
       {t_s, seq, wall_s, scalar("solve_us", "us"), scalar("iterations", "1"), scalar("cost", "1"),
        scalar("active_set_size", "1"), scalar("status", "1"), scalar("overrun", "1 (1: the solve overran)")}},
      {std::string(t::kHealth),
       {t_s, wall_s, text("source", 64), scalar("severity", "1 (0 info, 1 warning, 2 error, 3 fatal)"),
        scalar("code", "1 (docs/registry.md)"), text("text", 4096), text("actuators", 512)}},
      {std::string(t::kFault),
       {t_s, wall_s, text("target", 128), text("kind", 64), vec("parameters", "as the fault kind defines them"),
        scalar("duration_s", "s")}},
  };
}

// What --building gives the record: the names of the DOFs and of the state, the sensors' units.
struct BuildingNames {
  std::string file_hash;
  std::vector<std::string> dofs, state, sensor_units;
};

BuildingNames building_names(const std::string& path) {
  BuildingNames n;
  const hil::model::Building b = hil::model::parse_building_file(path);
  const hil::model::PhModel m = hil::model::assemble_model(b);
  n.file_hash = hil::model::file_hash(path);
  for (const hil::model::DofLabel& d : m.dofs)
    n.dofs.push_back("node " + std::to_string(b.node_ids.at(static_cast<size_t>(d.node))) + " " +
                     hil::model::component_name(d.component));
  for (const char* pq : {"p ", "q "})
    for (const std::string& d : n.dofs) n.state.push_back(pq + d);
  for (const hil::model::SensorInfo& s : m.sensors) {
    const bool rot = s.component >= 3;
    switch (s.kind) {
      case hil::model::SensorKind::kStroke: n.sensor_units.push_back("m"); break;
      case hil::model::SensorKind::kStrokeRate: n.sensor_units.push_back("m/s"); break;
      case hil::model::SensorKind::kDisplacement: n.sensor_units.push_back(rot ? "rad" : "m"); break;
      case hil::model::SensorKind::kVelocity: n.sensor_units.push_back(rot ? "rad/s" : "m/s"); break;
      case hil::model::SensorKind::kStrain: n.sensor_units.push_back("1"); break;
    }
  }
  return n;
}

void common(TopicWriter& tab, uint64_t stamp_ns, uint64_t seq, double wall_s) {
  tab.scalar("t_s", hil::dds::stamp_to_s(stamp_ns));
  tab.scalar("seq", static_cast<double>(seq));
  tab.scalar("wall_s", wall_s);
}

std::vector<double> to_double(const std::vector<bool>& v) { return {v.begin(), v.end()}; }
std::vector<double> to_double(const std::vector<uint8_t>& v) { return {v.begin(), v.end()}; }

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
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  hil::init_logging("hil-recorder");  // logs on stderr: stdout is the control protocol's JSON answers
  ::signal(SIGINT, on_signal);
  ::signal(SIGTERM, on_signal);
  ::signal(SIGPIPE, SIG_IGN);

  return hil::dds::run_process("hil-recorder", [&]() -> int {
    BuildingNames names;
    if (!building.empty()) names = building_names(building);  // a bad file: exit 2 before anything starts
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
    hil::dds::Participant p("hil-recorder", opt);
    hil::dds::Reader<hil::msg::ModelInfo> r_info(p, t::kModelInfo);
    hil::dds::Reader<hil::msg::SensorFrame> r_sensors(p, t::kSensors);
    hil::dds::Reader<hil::msg::PlantTruth> r_truth(p, t::kTruth);
    hil::dds::Reader<hil::msg::StateEstimate> r_est(p, t::kEstimate);
    hil::dds::Reader<hil::msg::ActuatorCommand> r_cmd(p, t::kCommand);
    hil::dds::Reader<hil::msg::ActuatorState> r_act(p, t::kActuatorState);
    hil::dds::Reader<hil::msg::MpcDiagnostics> r_diag(p, t::kMpcDiagnostics);
    hil::dds::Reader<hil::msg::HealthEvent> r_health(p, t::kHealth);
    hil::dds::Reader<hil::msg::FaultCommand> r_fault(p, t::kFault);
    hil::dds::Writer<hil::msg::FaultCommand> w_fault(p, t::kFault);
    hil::dds::Writer<hil::msg::HealthEvent> w_health(p, t::kHealth);

    hil::record::RecordFile record(out, record_topics(), attributes, deflate_level);
    spdlog::info("hil-recorder: recording into {} (flushed every {} s)", out, flush_period_s);
    const auto t0 = std::chrono::steady_clock::now();
    auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    double sim_time_s = 0.0, energy_J = 0.0, initial_energy_J = -1.0;
    uint64_t last_stamp_ns = 0;

    auto drain = [&] {
      const double w = wall();
      hil::msg::ModelInfo mi;
      while (r_info.take(mi)) {
        TopicWriter& tab = record.topic(t::kModelInfo);
        tab.text("building_name", mi.building_name());
        tab.text("building_hash", mi.building_hash());
        tab.text("matrix_hash", mi.matrix_hash());
        tab.scalar("n_dof", mi.n_dof());
        tab.scalar("n_state", mi.n_state());
        tab.scalar("n_actuators", mi.n_actuators());
        tab.scalar("n_sensors", mi.n_sensors());
        tab.texts("actuator_names", mi.actuator_names());
        tab.vector("force_max_N", mi.force_max_N());
        tab.texts("sensor_names", mi.sensor_names());
        tab.scalar("control_period_s", mi.control_period_s());
        tab.scalar("sensor_period_s", mi.sensor_period_s());
        if (!building.empty() && mi.building_hash() == names.file_hash) {
          tab.texts("dof_names", names.dofs);
          if (mi.n_state() == names.state.size()) tab.texts("state_names", names.state);  // not for a reduced model
          if (mi.n_sensors() == names.sensor_units.size()) tab.texts("sensor_units", names.sensor_units);
        } else if (!building.empty()) {
          spdlog::warn("hil-recorder: model/info is of building hash {}, not of --building {} ({}): no DOF names",
                       mi.building_hash(), building, names.file_hash);
        }
        tab.end_row();
      }
      hil::msg::SensorFrame sf;
      while (r_sensors.take(sf)) {
        TopicWriter& tab = record.topic(t::kSensors);
        common(tab, sf.stamp_ns(), sf.seq(), w);
        tab.vector("values", sf.values());
        tab.vector("valid", to_double(sf.valid()));
        tab.end_row();
      }
      hil::msg::PlantTruth tr;
      while (r_truth.take(tr)) {
        TopicWriter& tab = record.topic(t::kTruth);
        common(tab, tr.stamp_ns(), tr.seq(), w);
        tab.vector("x", tr.x());
        tab.scalar("hamiltonian_J", tr.hamiltonian_J());
        tab.scalar("supplied_J", tr.supplied_J());
        tab.scalar("dissipated_J", tr.dissipated_J());
        tab.scalar("external_J", tr.external_J());
        tab.scalar("lateness_s", tr.lateness_s());
        tab.end_row();
        if (initial_energy_J < 0) initial_energy_J = tr.hamiltonian_J();
        sim_time_s = hil::dds::stamp_to_s(tr.stamp_ns());
        energy_J = tr.hamiltonian_J();
        last_stamp_ns = tr.stamp_ns();
      }
      hil::msg::StateEstimate se;
      while (r_est.take(se)) {
        TopicWriter& tab = record.topic(t::kEstimate);
        common(tab, se.stamp_ns(), se.seq(), w);
        tab.vector("x", se.x());
        tab.vector("std_dev", se.std_dev());
        tab.scalar("residual", se.residual());
        tab.scalar("solve_us", se.solve_us());
        tab.text("method", se.method());
        tab.end_row();
      }
      hil::msg::ActuatorCommand ac;
      while (r_cmd.take(ac)) {
        TopicWriter& tab = record.topic(t::kCommand);
        common(tab, ac.stamp_ns(), ac.seq(), w);
        tab.vector("force_N", ac.force_N());
        tab.scalar("valid_until_s", hil::dds::stamp_to_s(ac.valid_until_ns()));
        tab.end_row();
      }
      hil::msg::ActuatorState as;
      while (r_act.take(as)) {
        TopicWriter& tab = record.topic(t::kActuatorState);
        common(tab, as.stamp_ns(), as.seq(), w);
        tab.vector("force_N", as.force_N());
        tab.vector("stroke_m", as.stroke_m());
        tab.vector("status", to_double(as.status()));
        tab.end_row();
      }
      hil::msg::MpcDiagnostics md;
      while (r_diag.take(md)) {
        TopicWriter& tab = record.topic(t::kMpcDiagnostics);
        common(tab, md.stamp_ns(), md.seq(), w);
        tab.scalar("solve_us", md.solve_us());
        tab.scalar("iterations", md.iterations());
        tab.scalar("cost", md.cost());
        tab.scalar("active_set_size", md.active_set_size());
        tab.scalar("status", md.status());
        tab.scalar("overrun", md.overrun());
        tab.end_row();
      }
      hil::msg::HealthEvent he;
      while (r_health.take(he)) {
        TopicWriter& tab = record.topic(t::kHealth);
        tab.scalar("t_s", hil::dds::stamp_to_s(he.stamp_ns()));
        tab.scalar("wall_s", w);
        tab.text("source", he.source());
        tab.scalar("severity", static_cast<double>(he.severity()));
        tab.scalar("code", he.code());
        tab.text("text", he.text());
        std::string names;
        for (const auto& a : he.actuators()) names += (names.empty() ? "" : " ") + a;
        tab.text("actuators", names);
        tab.end_row();
      }
      hil::msg::FaultCommand fc;
      while (r_fault.take(fc)) {
        TopicWriter& tab = record.topic(t::kFault);
        tab.scalar("t_s", hil::dds::stamp_to_s(fc.stamp_ns()));
        tab.scalar("wall_s", w);
        tab.text("target", fc.target());
        tab.text("kind", fc.kind());
        tab.vector("parameters", fc.parameters());
        tab.scalar("duration_s", fc.duration_s());
        tab.end_row();
      }
    };

    // Each reader's topic, its matched writers (our own writers not counted) and what DDS never delivered to it.
    struct ReaderStatus {
      std::string_view topic;
      int matched;
      hil::dds::ReaderLoss loss;
    };
    auto readers = [&] {
      auto of = [](const auto& r, int own_writers = 0) {
        return ReaderStatus{r.topic_name(), r.matched() - own_writers, r.loss()};
      };
      return std::vector<ReaderStatus>{of(r_info),   of(r_sensors), of(r_truth),     of(r_est),
                                       of(r_cmd),    of(r_act),     of(r_diag),      of(r_health, 1),
                                       of(r_fault, 1)};
    };
    // The status answer: numbers at 6 significant digits, as std::ostream printed them before (the launcher
    // reads wall_s, matched and rows).
    auto status_json = [&] {
      hil::Json j;
      j["sim_time_s"] = hil::json::significant(sim_time_s, 6);
      j["energy_J"] = hil::json::significant(energy_J, 6);
      j["wall_s"] = hil::json::significant(wall(), 6);
      // lost: samples DDS will never deliver to the recorder (a writer's GAP; rejected: this reader's limits), per
      // topic with any: the launcher puts them beside record_complete (docs/recorder.md).
      j["matched"] = hil::Json::object();
      j["lost"] = hil::Json::object();
      for (const ReaderStatus& r : readers()) {
        const std::string topic(r.topic);
        j["matched"][topic] = r.matched;
        if (r.loss.lost + r.loss.rejected > 0) j["lost"][topic] = {{"lost", r.loss.lost}, {"rejected", r.loss.rejected}};
      }
      j["rows"] = hil::Json::object();
      for (const TopicSpec& spec : record_topics()) {  // the topics that have rows
        const size_t rows = record.topic(spec.key).rows();
        if (rows > 0) j["rows"][spec.key] = rows;
      }
      return j;
    };

    auto write = [&] {
      drain();
      for (const ReaderStatus& r : readers())
        if (r.loss.lost + r.loss.rejected > 0)
          spdlog::warn("hil-recorder: {}: {} sample(s) that DDS never delivered ({} lost, {} rejected)", r.topic,
                       r.loss.lost + r.loss.rejected, r.loss.lost, r.loss.rejected);
      record.close();
      answer({{"written", out}});
    };

    std::string pending;
    double next_progress = progress_period_s;
    double next_flush = flush_period_s;
    bool stdin_open = true;
    while (!g_stop) {
      drain();
      if (wall() >= next_flush) {  // what a crash may lose: the rows since the last flush
        record.flush();
        next_flush = wall() + flush_period_s;
      }
      if (progress_period_s > 0 && wall() >= next_progress) {
        next_progress += progress_period_s;
        const double rtf = wall() > 0 ? sim_time_s / wall() : 0.0;
        std::fprintf(stderr, "[recorder] sim t = %.3f s | real-time factor %.2f | energy %.1f J (%.1f %% of initial) | truth rows %zu\n",
                     sim_time_s, rtf, energy_J, initial_energy_J > 0 ? 100.0 * energy_J / initial_energy_J : 0.0,
                     record.topic(t::kTruth).rows());
      }
      if (!stdin_open) { std::this_thread::sleep_for(std::chrono::milliseconds(2)); continue; }
      pollfd pfd{0, POLLIN, 0};
      if (::poll(&pfd, 1, 2) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::read(0, buf, sizeof buf);
      if (n <= 0) { stdin_open = false; continue; }  // no controller: record until a signal
      pending.append(buf, static_cast<size_t>(n));
      size_t nl;
      while ((nl = pending.find('\n')) != std::string::npos) {
        std::istringstream line(pending.substr(0, nl));
        pending.erase(0, nl + 1);
        std::string cmd;
        line >> cmd;
        if (cmd == "status") {
          drain();
          answer(status_json());
        } else if (cmd == "fault" || cmd == "fault_at") {
          drain();  // "now" is the newest plant/truth sample delivered, not the one of the last loop turn
          hil::msg::FaultCommand f;
          std::string target, kind;
          double duration = 0;
          uint64_t stamp_ns = last_stamp_ns;  // "fault": now; "fault_at": its own start
          bool ok = true;
          if (cmd == "fault_at") {
            double at_s = -1;
            ok = static_cast<bool>(line >> at_s) && std::isfinite(at_s) && at_s >= 0 && at_s <= 1e9;
            if (ok) stamp_ns = hil::dds::s_to_stamp(at_s);
          }
          line >> target >> kind >> duration;
          if (!ok || !line) {
            answer({{"error", cmd + ": expected " + (cmd == "fault_at" ? "T_S (>= 0) " : "") +
                                  "TARGET KIND DURATION_S [P...]"}});
            continue;
          }
          std::vector<double> params;
          double v;
          while (line >> v) params.push_back(v);
          f.stamp_ns(stamp_ns);
          f.target(target);
          f.kind(kind);
          f.duration_s(duration);
          f.parameters(params);
          w_fault.write(f);
          answer({{"fault_sent", target + " " + kind}});
        } else if (cmd == "health") {
          drain();
          hil::msg::HealthEvent h;
          std::string source;
          int severity = 0;
          uint32_t code = 0;
          line >> source >> severity >> code;
          std::string text;
          std::getline(line, text);
          h.stamp_ns(last_stamp_ns);
          h.source(source);
          h.severity(static_cast<hil::msg::Severity>(std::clamp(severity, 0, 3)));
          h.code(code);
          h.text(text.size() > 1 ? text.substr(1) : text);
          w_health.write(h);
          answer({{"health_sent", true}});
        } else if (cmd == "stop") {
          write();
          return 0;
        } else if (!cmd.empty()) {
          answer({{"error", "unknown command '" + cmd + "'"}});
        }
      }
    }
    write();
    return 0;
  });
}

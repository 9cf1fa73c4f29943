// hil-recorder: subscribes to every topic of the testbench and writes them to one MAT file (v5) at the end;
// also the launcher's bridge into DDS. Control protocol on stdin, one command per line:
//   status                              -> one JSON line on stdout: matched writers and rows per topic, sim time
//   fault TARGET KIND DURATION_S [P...] -> publishes a FaultCommand on system/fault, stamped with the last
//                                          simulation time seen on plant/truth (a target applies it on arrival)
//   fault_at T_S TARGET KIND DURATION_S [P...]
//                                       -> the same, stamped T_S (simulation time, s): a target that honours
//                                          stamps (plant_sim) begins the fault at T_S exactly
//   health SOURCE SEVERITY CODE TEXT... -> publishes a HealthEvent on system/health (SEVERITY 0..3)
//   stop                                -> writes the MAT file, prints {"written": PATH}, exits 0
// SIGINT/SIGTERM and end of stdin also write the file and exit. A progress line goes to stderr every
// --progress-period-s wall seconds: simulation time, real-time factor, energy left.
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "deploy/recorder/record_table.hpp"
#include "idl/dds.hpp"

namespace {
namespace t = hil::dds::topics;
using hil::record::Table;
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

void common(Table& tab, uint64_t stamp_ns, uint64_t seq, double wall_s) {
  tab.scalar("t_s", hil::dds::stamp_to_s(stamp_ns));
  tab.scalar("seq", static_cast<double>(seq));
  tab.scalar("wall_s", wall_s);
}

std::vector<double> to_double(const std::vector<bool>& v) { return {v.begin(), v.end()}; }
std::vector<double> to_double(const std::vector<uint8_t>& v) { return {v.begin(), v.end()}; }

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') { o += '\\'; o += c; }
    else if (static_cast<unsigned char>(c) < 0x20) o += ' ';
    else o += c;
  }
  return o;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hil-recorder: record every topic to a MAT file; the launcher's DDS bridge"};
  std::string out = "record.mat";
  double progress_period_s = 1.0;
  std::string profiles;
  app.add_option("--out", out, "MAT file to write")->required();
  app.add_option("--progress-period-s", progress_period_s, "wall seconds between progress lines (0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--dds-profiles", profiles, "Fast DDS QoS profiles XML");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  ::signal(SIGINT, on_signal);
  ::signal(SIGTERM, on_signal);
  ::signal(SIGPIPE, SIG_IGN);

  try {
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

    std::map<std::string, Table> tables;
    const auto t0 = std::chrono::steady_clock::now();
    auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    double sim_time_s = 0.0, energy_J = 0.0, initial_energy_J = -1.0;
    uint64_t last_stamp_ns = 0;

    auto drain = [&] {
      const double w = wall();
      hil::msg::ModelInfo mi;
      while (r_info.take(mi)) {
        Table& tab = tables[std::string(t::kModelInfo)];
        tab.text("building_name", mi.building_name());
        tab.text("building_hash", mi.building_hash());
        tab.text("matrix_hash", mi.matrix_hash());
        tab.scalar("n_state", mi.n_state());
        tab.scalar("n_actuators", mi.n_actuators());
        tab.scalar("n_sensors", mi.n_sensors());
        tab.vector("force_max_N", mi.force_max_N());
        tab.scalar("control_period_s", mi.control_period_s());
        tab.scalar("sensor_period_s", mi.sensor_period_s());
        tab.end_row();
      }
      hil::msg::SensorFrame sf;
      while (r_sensors.take(sf)) {
        Table& tab = tables[std::string(t::kSensors)];
        common(tab, sf.stamp_ns(), sf.seq(), w);
        tab.vector("values", sf.values());
        tab.vector("valid", to_double(sf.valid()));
        tab.end_row();
      }
      hil::msg::PlantTruth tr;
      while (r_truth.take(tr)) {
        Table& tab = tables[std::string(t::kTruth)];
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
        Table& tab = tables[std::string(t::kEstimate)];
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
        Table& tab = tables[std::string(t::kCommand)];
        common(tab, ac.stamp_ns(), ac.seq(), w);
        tab.vector("force_N", ac.force_N());
        tab.scalar("valid_until_s", hil::dds::stamp_to_s(ac.valid_until_ns()));
        tab.end_row();
      }
      hil::msg::ActuatorState as;
      while (r_act.take(as)) {
        Table& tab = tables[std::string(t::kActuatorState)];
        common(tab, as.stamp_ns(), as.seq(), w);
        tab.vector("force_N", as.force_N());
        tab.vector("stroke_m", as.stroke_m());
        tab.vector("status", to_double(as.status()));
        tab.end_row();
      }
      hil::msg::MpcDiagnostics md;
      while (r_diag.take(md)) {
        Table& tab = tables[std::string(t::kMpcDiagnostics)];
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
        Table& tab = tables[std::string(t::kHealth)];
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
        Table& tab = tables[std::string(t::kFault)];
        tab.scalar("t_s", hil::dds::stamp_to_s(fc.stamp_ns()));
        tab.scalar("wall_s", w);
        tab.text("target", fc.target());
        tab.text("kind", fc.kind());
        tab.vector("parameters", fc.parameters());
        tab.scalar("duration_s", fc.duration_s());
        tab.end_row();
      }
    };

    auto status_json = [&] {
      std::ostringstream js;
      js << "{\"sim_time_s\":" << sim_time_s << ",\"energy_J\":" << energy_J << ",\"wall_s\":" << wall()
         << ",\"matched\":{";
      const std::pair<const char*, int> m[] = {
          {"model/info", r_info.matched()},       {"plant/sensors", r_sensors.matched()},
          {"plant/truth", r_truth.matched()},     {"estimator/state", r_est.matched()},
          {"mpc/command", r_cmd.matched()},       {"actuators/state", r_act.matched()},
          {"mpc/diagnostics", r_diag.matched()},  {"system/health", r_health.matched() - 1},
          {"system/fault", r_fault.matched() - 1}};  // minus our own writers
      for (size_t i = 0; i < std::size(m); ++i) js << (i ? "," : "") << '"' << m[i].first << "\":" << m[i].second;
      js << "},\"rows\":{";
      bool first = true;
      for (auto& [k, tab] : tables) { js << (first ? "" : ",") << '"' << k << "\":" << tab.rows(); first = false; }
      js << "}}";
      return js.str();
    };

    auto write = [&] {
      drain();
      hil::record::write_mat(out, tables);
      std::cout << "{\"written\":\"" << json_escape(out) << "\"}" << std::endl;
    };

    std::string pending;
    double next_progress = progress_period_s;
    bool stdin_open = true;
    while (!g_stop) {
      drain();
      if (progress_period_s > 0 && wall() >= next_progress) {
        next_progress += progress_period_s;
        const double rtf = wall() > 0 ? sim_time_s / wall() : 0.0;
        std::fprintf(stderr, "[recorder] sim t = %.3f s | real-time factor %.2f | energy %.1f J (%.1f %% of initial) | truth rows %zu\n",
                     sim_time_s, rtf, energy_J, initial_energy_J > 0 ? 100.0 * energy_J / initial_energy_J : 0.0,
                     tables.count(std::string(t::kTruth)) ? tables[std::string(t::kTruth)].rows() : size_t(0));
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
          std::cout << status_json() << std::endl;
        } else if (cmd == "fault" || cmd == "fault_at") {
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
            std::cout << "{\"error\":\"" << cmd << ": expected " << (cmd == "fault_at" ? "T_S (>= 0) " : "")
                      << "TARGET KIND DURATION_S [P...]\"}" << std::endl;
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
          std::cout << "{\"fault_sent\":\"" << json_escape(target + " " + kind) << "\"}" << std::endl;
        } else if (cmd == "health") {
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
          std::cout << "{\"health_sent\":true}" << std::endl;
        } else if (cmd == "stop") {
          write();
          return 0;
        } else if (!cmd.empty()) {
          std::cout << "{\"error\":\"unknown command '" << json_escape(cmd) << "'\"}" << std::endl;
        }
      }
    }
    write();
    return 0;
  } catch (const std::exception& e) {
    spdlog::error("hil-recorder: {}", e.what());
    return 1;
  }
}

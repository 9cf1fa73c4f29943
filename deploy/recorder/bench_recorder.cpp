// bench_recorder: hil-recorder's memory at the soak's rates without the loop (docs/recorder.md, "Memory and
// size"). Starts build/bin/hil-recorder (optionally under a wrapper such as heaptrack), publishes what
// soak-realtime.toml publishes, at its rates and sizes, from one participant on a private domain: model/info
// once, plant/sensors at 1 kHz (72 values and validity flags), plant/truth, estimator/state (x and std_dev),
// mpc/command and mpc/diagnostics at 100 Hz (304 states, 28 actuators; the paper tower), one system/health
// event every 10 s; samples the recorder's VmRSS and the file's size every --sample-period-s, then stops the
// recorder. Prints one line per sample ("t_s rss_kB file_bytes") on stderr and one JSON line on stdout:
// RSS at start, after 1 min, at the end, and the slope over the second half (least squares, MiB/min; the
// launcher's "Memory" table computes it the same way, deploy/launcher/hil/report.py), the recorder's CPU
// time over the run as a percentage of one core, and the file's size and rate; whether the recorder kept up: per
// topic the samples published, the rows in the record, the seqs missing from it, and the recorder's last status
// "lost" (docs/recorder.md, "Keeping up"). The 48-storey tower's sizes: --n-state 2320 --n-sensors 394
// --n-actuators 140.
//   build/bin/bench_recorder --duration-s 300 --out out/rec/record.h5
//   build/bin/bench_recorder --duration-s 120 --out out/rec/record.h5 --wrap "heaptrack -o out/rec/ht"
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "deploy/recorder/record_file.hpp"
#include "idl/child_process.hpp"
#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"

namespace {

// VmRSS of pid in kB (0 when it is gone). With a wrapper, the recorder is the wrapper's descendant: the
// newest process whose executable is the recorder's.
long rss_kB(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return 0;
}

pid_t find_recorder(const std::string& exe, pid_t fallback) {
  pid_t found = 0;
  for (const auto& e : std::filesystem::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::error_code ec;
    const auto target = std::filesystem::read_symlink(e.path() / "exe", ec);
    if (ec || target != exe) continue;
    std::ifstream st(e.path() / "stat");
    std::string dummy, state;
    pid_t ppid = 0, pgrp = 0;
    st >> dummy >> dummy >> state >> ppid >> pgrp;
    if (pgrp == fallback) found = std::max<pid_t>(found, std::stoi(name));  // in the child's process group
  }
  return found ? found : fallback;
}

// Least-squares slope of y over x.
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  if (x.size() < 2) return 0.0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) sx += x[i], sy += y[i], sxx += x[i] * x[i], sxy += x[i] * y[i];
  const double d = n * sxx - sx * sx;
  return d != 0 ? (n * sxy - sx * sy) / d : 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_recorder: hil-recorder's memory at the soak's rates (a synthetic publisher)"};
  double duration_s = 300, sample_period_s = 2, flush_period_s = 0.5;
  int n_state = 304, n_sensors = 72, n_actuators = 28, deflate_level = 0;
  std::string out, wrap, recorder = "";
  app.add_option("--out", out, "the record the recorder writes (replaced)")->required();
  app.add_option("--duration-s", duration_s, "wall seconds of publishing")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--sample-period-s", sample_period_s, "wall seconds between RSS samples")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--flush-period-s", flush_period_s, "the recorder's --flush-period-s")->capture_default_str();
  app.add_option("--n-state", n_state, "entries of x and std_dev")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--n-sensors", n_sensors, "sensor values per frame")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--n-actuators", n_actuators, "forces per command")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--deflate-level", deflate_level, "the recorder's --deflate-level")->capture_default_str();
  app.add_option("--recorder", recorder, "the recorder executable (default: hil-recorder beside this program)");
  app.add_option("--wrap", wrap, "a command line the recorder runs under (split at spaces), e.g. \"heaptrack -o F\"");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  if (recorder.empty())
    recorder = (std::filesystem::canonical("/proc/self/exe").parent_path() / "hil-recorder").string();
  recorder = std::filesystem::canonical(recorder).string();

  const std::string domain = std::to_string(100 + ::getpid() % 100);
  ::setenv("HIL_DOMAIN_ID", domain.c_str(), 1);
  std::vector<std::string> cmd;
  std::istringstream ws(wrap);
  for (std::string w; ws >> w;) cmd.push_back(w);
  if (!cmd.empty() && cmd[0].find('/') == std::string::npos) {  // execv needs a path: look the wrapper up
    for (const char* dir : {"/usr/bin/", "/usr/local/bin/", "/bin/"})
      if (std::filesystem::exists(std::string(dir) + cmd[0])) { cmd[0] = dir + cmd[0]; break; }
  }
  for (std::string a : {recorder, std::string("--out"), out, std::string("--progress-period-s"), std::string("0"),
                        std::string("--flush-period-s"), std::to_string(flush_period_s),
                        std::string("--deflate-level"), std::to_string(deflate_level)})
    cmd.push_back(a);
  const std::string log = out + ".recorder.log";
  std::map<std::string, std::string> env = {{"HIL_DOMAIN_ID", domain}};
  const auto profiles = std::filesystem::canonical("/proc/self/exe").parent_path() / "../../deploy/dds/profiles.xml";
  if (!std::getenv("HIL_DDS_PROFILES") && std::filesystem::exists(profiles))  // a recorder copied elsewhere
    env["HIL_DDS_PROFILES"] = std::filesystem::canonical(profiles).string();
  hil::proc::ChildProcess rec(cmd, env, log, /*pipe_stdin=*/true);

  namespace t = hil::dds::topics;
  hil::dds::Participant p("bench_recorder");
  hil::dds::Writer<hil::msg::ModelInfo> w_info(p, t::kModelInfo);
  hil::dds::Writer<hil::msg::SensorFrame> w_sensors(p, t::kSensors);
  hil::dds::Writer<hil::msg::PlantTruth> w_truth(p, t::kTruth);
  hil::dds::Writer<hil::msg::StateEstimate> w_est(p, t::kEstimate);
  hil::dds::Writer<hil::msg::ActuatorCommand> w_cmd(p, t::kCommand);
  hil::dds::Writer<hil::msg::MpcDiagnostics> w_diag(p, t::kMpcDiagnostics);
  hil::dds::Writer<hil::msg::HealthEvent> w_health(p, t::kHealth);
  using namespace std::chrono_literals;
  if (!w_truth.wait_for_readers(1, 60s) || !w_sensors.wait_for_readers(1, 10s) || !w_est.wait_for_readers(1, 10s) ||
      !w_cmd.wait_for_readers(1, 10s) || !w_diag.wait_for_readers(1, 10s) || !w_health.wait_for_readers(1, 10s)) {
    std::cerr << "bench_recorder: the recorder's readers did not match; its log:\n" << rec.output();
    return 1;
  }
  const pid_t pid = find_recorder(recorder, rec.pid());

  hil::msg::ModelInfo mi;
  mi.building_name("bench_recorder");
  mi.n_state(n_state);
  mi.n_dof(n_state / 2);
  mi.n_sensors(n_sensors);
  mi.n_actuators(n_actuators);
  std::vector<std::string> names;
  for (int i = 0; i < n_actuators; ++i) names.push_back("A" + std::to_string(i));
  mi.actuator_names(names);
  mi.force_max_N(std::vector<double>(n_actuators, 1e4));
  names.clear();
  for (int i = 0; i < n_sensors; ++i) names.push_back("S" + std::to_string(i));
  mi.sensor_names(names);
  mi.control_period_s(0.01);
  mi.sensor_period_s(0.001);
  w_info.write(mi);

  std::vector<double> ts, rss;
  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0;
  double next_sample = 0;
  std::vector<double> values(n_sensors), x(n_state), sd(n_state), force(n_actuators);
  std::vector<bool> valid(n_sensors, true);
  uint64_t n_sensors_published = 0, n_truth_published = 0;
  for (uint64_t k = 0;; ++k) {  // k: simulated milliseconds, paced at wall time
    const double w = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (w >= next_sample) {
      const long kB = rss_kB(pid);
      std::error_code ec;
      const auto bytes = std::filesystem::file_size(out, ec);
      std::fprintf(stderr, "%.1f %ld %llu\n", w, kB, static_cast<unsigned long long>(ec ? 0 : bytes));
      ts.push_back(w);
      rss.push_back(static_cast<double>(kB));
      next_sample += sample_period_s;
    }
    if (w >= duration_s || !rec.running()) break;
    const uint64_t stamp = k * 1'000'000ull;
    for (int i = 0; i < n_sensors; ++i) values[i] = std::sin(1e-3 * k + i);
    hil::msg::SensorFrame sf;
    sf.stamp_ns(stamp);
    sf.seq(k);
    sf.values(values);
    sf.valid(valid);
    w_sensors.write(sf);
    ++n_sensors_published;
    if (k % 10 == 0) {
      for (int i = 0; i < n_state; ++i) x[i] = std::cos(1e-3 * k + i), sd[i] = 1e-3 * (1 + i);
      for (int i = 0; i < n_actuators; ++i) force[i] = 100.0 * std::sin(1e-2 * k + i);
      hil::msg::PlantTruth tr;
      tr.stamp_ns(stamp);
      tr.seq(k / 10);
      tr.x(x);
      tr.hamiltonian_J(1.0 / (1 + k));
      w_truth.write(tr);
      ++n_truth_published;
      hil::msg::StateEstimate se;
      se.stamp_ns(stamp);
      se.seq(k / 10);
      se.x(x);
      se.std_dev(sd);
      se.method("mhe");
      se.solve_us(900);
      w_est.write(se);
      hil::msg::ActuatorCommand ac;
      ac.stamp_ns(stamp);
      ac.seq(k / 10);
      ac.force_N(force);
      ac.valid_until_ns(stamp + 20'000'000ull);
      w_cmd.write(ac);
      hil::msg::MpcDiagnostics md;
      md.stamp_ns(stamp);
      md.seq(k / 10);
      md.solve_us(500);
      md.iterations(3);
      w_diag.write(md);
    }
    if (k % 10000 == 5000) {
      hil::msg::HealthEvent he;
      he.stamp_ns(stamp);
      he.source("bench_recorder");
      he.severity(hil::msg::SEVERITY_WARNING);
      he.code(1);
      he.text("a warning every 10 s, as plant_sim's lateness warnings in a loaded soak");
      w_health.write(he);
    }
    next += 1ms;
    std::this_thread::sleep_until(next);
  }
  double cpu_s = 0;  // the recorder's CPU time (user + system) over the run
  {
    std::ifstream st("/proc/" + std::to_string(pid) + "/stat");
    std::string text((std::istreambuf_iterator<char>(st)), std::istreambuf_iterator<char>());
    std::istringstream f(text.substr(text.rfind(')') + 2));
    std::string field;
    double utime = 0, stime = 0;
    for (int i = 3; i <= 15 && f >> field; ++i) {
      if (i == 14) utime = std::stod(field);
      if (i == 15) stime = std::stod(field);
    }
    cpu_s = (utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  }
  // Every sample written must reach the recorder before it is asked (reliable writers: wait for the acks).
  w_sensors.wait_for_acknowledgments(30s);
  w_truth.wait_for_acknowledgments(30s);
  rec.write_stdin("status\nstop\n");
  const int rc = rec.wait(120s);

  std::vector<double> hx, hy;
  for (size_t i = ts.size() / 2; i < ts.size(); ++i) hx.push_back(ts[i] / 60.0), hy.push_back(rss[i] / 1024.0);
  auto at = [&](double s) {
    for (size_t i = 0; i < ts.size(); ++i)
      if (ts[i] >= s) return rss[i] / 1024.0;
    return rss.empty() ? 0.0 : rss.back() / 1024.0;
  };
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(out, ec);
  hil::Json j;
  j["duration_s"] = duration_s;
  j["recorder_exit"] = rc;
  j["rss_start_MiB"] = rss.empty() ? 0.0 : hil::json::rounded(rss.front() / 1024.0, 1);
  j["rss_1min_MiB"] = hil::json::rounded(at(60), 1);
  j["rss_end_MiB"] = rss.empty() ? 0.0 : hil::json::rounded(rss.back() / 1024.0, 1);
  j["slope_second_half_MiB_per_min"] = hil::json::rounded(slope(hx, hy), 3);
  j["recorder_cpu_percent"] = hil::json::rounded(100.0 * cpu_s / duration_s, 1);
  j["file_bytes"] = ec ? 0 : static_cast<unsigned long long>(bytes);
  j["file_MB_per_s"] = hil::json::rounded((ec ? 0.0 : bytes / 1e6) / duration_s, 2);
  // Kept up? Rows and seqs missing per topic against what was published, and the recorder's last "lost".
  auto missing = [&](const char* group, uint64_t published) {
    hil::Json m;
    m["published"] = published;
    try {
      size_t rows = 0, cols = 0;
      const std::vector<double> seq = hil::record::read_column(out, group, "seq", &rows, &cols);
      std::vector<bool> seen(published, false);
      for (double v : seq)
        if (v >= 0 && v < static_cast<double>(published)) seen[static_cast<size_t>(v)] = true;
      m["rows"] = rows;
      m["missing"] = static_cast<uint64_t>(std::count(seen.begin(), seen.end(), false));
    } catch (const std::exception& e) {
      m["error"] = e.what();
    }
    return m;
  };
  j["plant_sensors"] = missing("plant_sensors", n_sensors_published);
  j["plant_truth"] = missing("plant_truth", n_truth_published);
  j["lost"] = hil::Json::object();
  {
    std::istringstream log(rec.output());
    for (std::string line; std::getline(log, line);)
      if (line.rfind("{", 0) == 0 && line.find("\"lost\"") != std::string::npos) j["lost"] = hil::Json::parse(line)["lost"];
  }
  std::cout << hil::json::dump(j) << std::endl;
  if (rc != 0) std::cerr << "bench_recorder: the recorder exited " << rc << "; its log:\n" << rec.output();
  return rc == 0 ? 0 : 1;
}

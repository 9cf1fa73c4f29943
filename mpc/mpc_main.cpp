// mpc: the energy-optimal MPC process (README, "MPC process").
//
// Inputs:  estimator/state (StateEstimate), or with --state-source truth the plant's plant/truth (a mode for
//          tests and for runs without an estimator, named as such in every log line and diagnostics);
//          actuators/state (ActuatorState: a cylinder in FAULT_HOLD / FAULT_DISABLED or with a lost
//          heartbeat leaves the problem until it recovers); system/health (HealthEvent: an ERROR or FATAL
//          event naming actuators in HealthEvent::actuators takes them out too, an INFO one naming them brings
//          them back; events of its own and warnings change nothing).
// Outputs: mpc/command (ActuatorCommand, stamp = the state's stamp, valid_until = stamp + 2 periods),
//          mpc/diagnostics (MpcDiagnostics), system/health (HealthEvent: bad samples, overruns, exclusions).
// It answers every state sample exactly once (duplicates by stamp are ignored), so it follows plant_sim's
// lockstep as well as real time.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/dds.hpp"
#include "idl/reader_wait_cli.hpp"
#include "idl/realtime.hpp"
#include "idl/sample_checks.hpp"
#include "model/model_identity.hpp"
#include "model/building.hpp"
#include "mpc/mpc_controller.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

constexpr uint32_t kHealthMpcStarted = 7000;
constexpr uint32_t kHealthMpcBadState = 7001;
constexpr uint32_t kHealthMpcOverrun = 7002;
constexpr uint32_t kHealthMpcActuatorExcluded = 7003;
constexpr uint32_t kHealthMpcActuatorRestored = 7004;
constexpr uint32_t kHealthMpcShiftedPlan = 7005;
constexpr uint32_t kHealthMpcFinished = 7006;
constexpr uint32_t kHealthMpcBadActuatorState = 7007;
constexpr uint32_t kHealthMpcModelMismatch = 7008;
constexpr uint32_t kHealthMpcUnknownActuator = 7009;
constexpr uint32_t kHealthMpcStatesSkipped = 7010;
constexpr uint32_t kHealthMpcReadersMissing = 7011;  // warning: fewer mpc/command readers than expected at start
constexpr int kExitModelMismatch = 3;


double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double p99(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(0.99 * v.size())) - 1);
  std::nth_element(v.begin(), v.begin() + i, v.end());
  return v[i];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"mpc: energy-optimal model predictive control of an adaptive structure over DDS"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string cost = "ph", weight = "hamiltonian", state_source = "estimator", profiles;
  double mu = 1e-6, control_rate_hz = 100.0, horizon_s = 0.5, budget_ms = 5.0, duration_s = 0.0, idle_exit_s = 0.0;
  hil::dds::ReaderWait reader_wait{.health_code = kHealthMpcReadersMissing};
  bool json = false;
  app.add_option("--building", building, "building file (TOML)")->check(CLI::ExistingFile);
  app.add_option("--cost", cost, "ph: supplied energy u^T y (the paper's); lq: mu |u|^2")
      ->check(CLI::IsMember({"ph", "lq"}));
  app.add_option("--mu", mu, "quadratic cost weight (with --cost lq)")->check(CLI::PositiveNumber);
  app.add_option("--weight", weight, "state weight W")->check(CLI::IsMember({"hamiltonian", "top-storey"}));
  app.add_option("--control-rate-hz", control_rate_hz, "control rate = 1 / prediction step")
      ->check(CLI::Range(1.0, 10000.0));
  app.add_option("--horizon-s", horizon_s, "prediction horizon")->check(CLI::Range(1e-3, 60.0));
  app.add_option("--solve-budget-ms", budget_ms, "wall time allowed per solve")->check(CLI::PositiveNumber);
  app.add_option("--state-source", state_source, "estimator (estimator/state) or truth (plant/truth: tests only)")
      ->check(CLI::IsMember({"estimator", "truth"}));
  app.add_option("--duration-s", duration_s, "exit after answering the state at this simulation time (0: run)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit-s", idle_exit_s, "exit when no state arrived for this wall time (0: never)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--dds-profiles", profiles, "Fast DDS QoS profiles XML");
  hil::dds::add_reader_wait_options(app, reader_wait, "--wait-command-readers", "mpc/command",
                                    "plant_sim or actuator_gw, the estimator, hil-recorder");
  app.add_flag("--json", json, "print a JSON summary as the last line");
  int rt_priority = 0;
  app.add_option("--rt-priority", rt_priority, hil::rt::kHelp)->check(CLI::Range(0, 99))->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  ::signal(SIGINT, on_signal);
  ::signal(SIGTERM, on_signal);

  try {
    const hil::model::PhModel model = hil::model::load_model(building);
    hil::mpc::MpcConfig cfg;
    cfg.control_period_s = 1.0 / control_rate_hz;
    cfg.horizon_steps = std::max(1, static_cast<int>(std::lround(horizon_s * control_rate_hz)));
    cfg.cost = cost == "ph" ? hil::mpc::ControlCost::kSuppliedEnergy : hil::mpc::ControlCost::kQuadratic;
    cfg.mu = mu;
    cfg.weight = weight == "hamiltonian" ? hil::mpc::StateWeight::hamiltonian()
                                         : hil::mpc::StateWeight::dof_subset(hil::model::dofs_at_top_level(model));
    cfg.solve_budget_s = budget_ms * 1e-3;
    hil::mpc::MpcController controller(model, cfg);
    const int m = controller.n_inputs();
    const uint64_t period_ns = hil::dds::s_to_stamp(cfg.control_period_s);

    hil::dds::ParticipantOptions opt;
    opt.profiles_file = profiles;
    hil::rt::enter_realtime_logged(rt_priority);
    hil::dds::Participant participant("mpc", opt);
    std::optional<hil::dds::Reader<hil::msg::StateEstimate>> r_est;
    std::optional<hil::dds::Reader<hil::msg::PlantTruth>> r_truth;
    if (state_source == "truth") r_truth.emplace(participant, hil::dds::topics::kTruth);
    else r_est.emplace(participant, hil::dds::topics::kEstimate);
    hil::dds::Reader<hil::msg::ActuatorState> r_act(participant, hil::dds::topics::kActuatorState);
    hil::dds::Writer<hil::msg::ActuatorCommand> w_cmd(participant, hil::dds::topics::kCommand);
    hil::dds::Writer<hil::msg::MpcDiagnostics> w_diag(participant, hil::dds::topics::kMpcDiagnostics);
    hil::dds::Reader<hil::msg::ModelInfo> r_info(participant, hil::dds::topics::kModelInfo);
    hil::dds::HealthReporter health(participant, "mpc");
    const std::string own_matrix_hash = hil::model::matrix_hash(model);
    bool info_checked = false;
    const std::string mode_tag = state_source == "truth" ? " [state from plant/truth: test mode]" : "";
    {
      std::ostringstream s;
      s << "cost " << cost << (cost == "lq" ? " mu=" + std::to_string(mu) : "") << ", weight " << weight << ", "
        << cfg.horizon_steps << " steps of " << cfg.control_period_s * 1e3 << " ms, " << m << " inputs, n_state "
        << controller.n_state() << ", budget " << budget_ms << " ms" << mode_tag;
      spdlog::info("mpc: {}", s.str());
      health.report(0, hil::msg::SEVERITY_INFO, kHealthMpcStarted, s.str());
    }

    // Cylinder health from actuator_gw (actuators/health: under DDS Security only actuator_gw may publish
    // it; system/health, which every process may publish, takes no cylinder out).
    hil::dds::Reader<hil::msg::HealthEvent> r_cylinder_health(participant, hil::dds::topics::kActuatorHealth);
    hil::dds::await_readers(w_cmd, reader_wait, health);

    // An actuator is in the problem when actuators/state reports it healthy and no actuators/health event has
    // reported it faulty since (HealthEvent::actuators: ERROR or FATAL takes it out, INFO brings it back).
    std::vector<bool> status_ok(static_cast<size_t>(m), true), reported_faulty(static_cast<size_t>(m), false);
    std::vector<bool> healthy(static_cast<size_t>(m), true);
    std::vector<std::string> why_out(static_cast<size_t>(m));
    Eigen::VectorXd measured = Eigen::VectorXd::Zero(m);
    std::optional<uint64_t> last_answered;
    uint64_t seq = 0, overruns = 0, bad_states = 0, bad_actuator_states = 0, skipped_states = 0, skip_events = 0;
    std::vector<double> solve_ms;
    auto last_state_wall = std::chrono::steady_clock::now();
    Eigen::VectorXd last_force = Eigen::VectorXd::Zero(m);

    while (!g_stop) {
      // The plant's model/info (transient local: it arrives whenever plant_sim runs), once.
      if (hil::msg::ModelInfo info; !info_checked && r_info.take(info)) {
        info_checked = true;
        if (auto why = hil::dds::check_model_info_matches(info, own_matrix_hash, static_cast<size_t>(controller.n_state()),
                                                          static_cast<size_t>(m))) {
          health.report(0, hil::msg::SEVERITY_FATAL, kHealthMpcModelMismatch, *why + "; mpc stops");
          health.flush(std::chrono::seconds(2));
          return kExitModelMismatch;
        }
        spdlog::info("mpc: model/info matches this model (matrix hash {})", own_matrix_hash);
      }
      // Actuator health: the cylinders' status on actuators/state, and health events that name actuators.
      bool health_input = false;
      hil::msg::ActuatorState as;
      while (r_act.take(as)) {
        if (auto why = hil::dds::check_actuator_state(as, static_cast<size_t>(m))) {
          if (bad_actuator_states++ == 0)  // reported once; the count is in the summary
            health.report(as.stamp_ns(), hil::msg::SEVERITY_ERROR, kHealthMpcBadActuatorState,
                   "actuators/state sample rejected: " + *why + "; actuator health unchanged");
          continue;
        }
        for (size_t i = 0; i < static_cast<size_t>(m); ++i) {
          const bool ok = !hil::dds::actuator_status_faulty(as.status()[i]);
          if (!ok && status_ok[i]) why_out[i] = "faulty on actuators/state";
          status_ok[i] = ok;
          measured(static_cast<Eigen::Index>(i)) = as.force_N()[i];
        }
        health_input = true;
      }
      hil::msg::HealthEvent he;
      while (r_cylinder_health.take(he)) {
        if (he.source() == health.source() || he.actuators().empty()) continue;
        const bool faulty = he.severity() >= hil::msg::SEVERITY_ERROR;
        if (!faulty && he.severity() != hil::msg::SEVERITY_INFO) continue;  // a warning changes nothing
        for (const auto& name : he.actuators()) {
          const auto it = std::find_if(model.actuators.begin(), model.actuators.end(),
                                       [&](const auto& a) { return a.name == name; });
          if (it == model.actuators.end()) {
            health.report(last_answered.value_or(0), hil::msg::SEVERITY_WARNING, kHealthMpcUnknownActuator,
                          "health event " + std::to_string(he.code()) + " from " + he.source() +
                              " names actuator '" + name + "', which this model does not have; ignored");
            continue;
          }
          const auto i = static_cast<size_t>(it - model.actuators.begin());
          if (faulty && !reported_faulty[i])
            why_out[i] = "reported faulty by " + he.source() + " (health " + std::to_string(he.code()) + ")";
          reported_faulty[i] = faulty;
          health_input = true;
        }
      }
      if (health_input) {
        std::vector<bool> now(static_cast<size_t>(m));
        for (size_t i = 0; i < now.size(); ++i) now[i] = status_ok[i] && !reported_faulty[i];
        for (size_t i = 0; i < now.size(); ++i) {
          if (now[i] == healthy[i]) continue;
          const std::string& name = model.actuators[i].name;
          if (now[i])
            health.report(last_answered.value_or(0), hil::msg::SEVERITY_INFO, kHealthMpcActuatorRestored,
                          "actuator " + name + " back in the problem", {name});
          else
            health.report(last_answered.value_or(0), hil::msg::SEVERITY_WARNING, kHealthMpcActuatorExcluded,
                          "actuator " + name + " " + why_out[i] + ": out of the problem", {name});
        }
        healthy = now;
        controller.set_actuator_health(healthy, measured);
      }

      // The next state sample: after a stall several may be queued; only the newest valid one is answered (a
      // command for an older state would be expired on arrival), the others are counted and reported.
      uint64_t stamp = 0;
      std::vector<double> xs;
      std::optional<std::string> bad;  // why the sample is rejected (idl/sample_checks.hpp)
      auto take_state = [&](std::chrono::milliseconds wait) {
        if (r_truth) {
          hil::msg::PlantTruth t;
          if (!(wait.count() > 0 ? r_truth->take(t, wait) : r_truth->take(t))) return false;
          stamp = t.stamp_ns();
          xs = t.x();
          bad = hil::dds::check_state_vector(xs, static_cast<size_t>(controller.n_state()));
        } else {
          hil::msg::StateEstimate e;
          if (!(wait.count() > 0 ? r_est->take(e, wait) : r_est->take(e))) return false;
          stamp = e.stamp_ns();
          xs = e.x();
          bad = hil::dds::check_state_estimate(e, static_cast<size_t>(controller.n_state()));
        }
        return true;
      };
      bool got = take_state(std::chrono::milliseconds(20));
      if (got) {
        // Drain the queue: answer the newest valid sample (by stamp); every rejected one is still reported
        // (7001), so a burst of bad samples is never hidden behind a good one.
        struct Queued {
          uint64_t stamp;
          std::vector<double> xs;
          std::optional<std::string> bad;
        };
        std::vector<Queued> queue{{stamp, std::move(xs), bad}};
        while (take_state(std::chrono::milliseconds(0))) queue.push_back({stamp, std::move(xs), bad});
        size_t pick = queue.size() - 1;  // no valid sample: the last one (answered with the previous command)
        for (size_t i = 0; i < queue.size(); ++i)
          if (!queue[i].bad && (queue[pick].bad || queue[i].stamp > queue[pick].stamp)) pick = i;
        for (size_t i = 0; i < queue.size(); ++i) {
          if (i == pick || !queue[i].bad) continue;
          ++bad_states;
          health.report(queue[i].stamp, hil::msg::SEVERITY_ERROR, kHealthMpcBadState,
                        "state sample at t=" + std::to_string(hil::dds::stamp_to_s(queue[i].stamp)) +
                            " s rejected: " + *queue[i].bad + "; not answered (a newer state was queued)");
        }
        const uint64_t skipped = queue.size() - 1;
        stamp = queue[pick].stamp;
        xs = std::move(queue[pick].xs);
        bad = queue[pick].bad;
        skipped_states += skipped;
        if (skipped > 0 && (skip_events++ < 5 || skip_events % 100 == 0))
          health.report(stamp, hil::msg::SEVERITY_WARNING, kHealthMpcStatesSkipped,
                        std::to_string(skipped) + " other queued state sample(s) skipped: answering t = " +
                            std::to_string(hil::dds::stamp_to_s(stamp)) + " s, the newest valid one");
      }
      if (!got) {
        if (idle_exit_s > 0 && last_answered &&
            std::chrono::duration<double>(std::chrono::steady_clock::now() - last_state_wall).count() > idle_exit_s)
          break;
        continue;
      }
      last_state_wall = std::chrono::steady_clock::now();
      if (last_answered && stamp <= *last_answered) continue;  // duplicate or stale

      Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(xs.data(), static_cast<Eigen::Index>(xs.size()));
      Eigen::VectorXd force;
      hil::msg::MpcDiagnostics diag;
      if (bad) {
        ++bad_states;
        health.report(stamp, hil::msg::SEVERITY_ERROR, kHealthMpcBadState,
               "state sample at t=" + std::to_string(hil::dds::stamp_to_s(stamp)) + " s rejected: " + *bad +
                   "; previous command repeated");
        force = last_force;
        diag.status(2);
      } else {
        const hil::mpc::MpcStep step = controller.step(x);
        force = step.force_N;
        solve_ms.push_back(step.solution.solve_s * 1e3);
        diag.solve_us(static_cast<uint32_t>(step.solution.solve_s * 1e6));
        diag.iterations(static_cast<uint32_t>(step.solution.iterations));
        diag.cost(step.solution.objective);
        diag.active_set_size(static_cast<uint32_t>(step.solution.active_bounds));
        diag.status(step.solution.converged ? 0 : 1);
        diag.overrun(step.overrun);
        if (step.overrun) {
          ++overruns;
          if (overruns <= 5 || overruns % 100 == 0)
            health.report(stamp, hil::msg::SEVERITY_WARNING, kHealthMpcOverrun,
                   "solve took " + std::to_string(step.solution.solve_s * 1e3) + " ms > budget " +
                       std::to_string(budget_ms) + " ms (" + std::to_string(overruns) + " overruns)");
        }
        if (step.used_shifted_plan)
          health.report(stamp, hil::msg::SEVERITY_WARNING, kHealthMpcShiftedPlan, "solver result not finite: shifted plan sent");
      }
      last_force = force;
      hil::msg::ActuatorCommand cmd;
      cmd.stamp_ns(stamp);
      cmd.seq(seq);
      cmd.force_N(std::vector<double>(force.data(), force.data() + force.size()));
      cmd.valid_until_ns(stamp + 2 * period_ns);
      w_cmd.write(cmd);
      diag.stamp_ns(stamp);
      diag.seq(seq);
      w_diag.write(diag);
      ++seq;
      // A rejected sample is answered (the plant may wait for this tick) but does not count as answered: a
      // valid state of the same tick, or a bogus stamp far ahead, must not be ignored afterwards.
      if (!bad) last_answered = stamp;
      if (seq % 100 == 0)
        spdlog::info("mpc: t = {:.3f} s, {} commands, solve median {:.2f} ms{}", hil::dds::stamp_to_s(stamp), seq,
                     median(solve_ms), mode_tag);
      if (duration_s > 0 && hil::dds::stamp_to_s(stamp) + 0.5 * cfg.control_period_s >= duration_s) break;
    }
    w_cmd.wait_for_acknowledgments(std::chrono::seconds(2));
    std::ostringstream js;
    js << "{\"commands\":" << seq << ",\"solve_median_ms\":" << median(solve_ms) << ",\"solve_p99_ms\":" << p99(solve_ms)
       << ",\"overruns\":" << overruns << ",\"bad_states\":" << bad_states << ",\"skipped_states\":" << skipped_states
       << ",\"bad_actuator_states\":" << bad_actuator_states << "}";
    health.report(last_answered.value_or(0), hil::msg::SEVERITY_INFO, kHealthMpcFinished, js.str());
    health.flush(std::chrono::seconds(2));
    if (json) std::cout << js.str() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    spdlog::error("mpc: {}", e.what());
    return 1;
  }
}

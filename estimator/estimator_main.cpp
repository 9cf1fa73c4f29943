// estimator: the state-estimation process of the loop.
//
// Subscribes plant/sensors (SensorFrame, at the sensor rate) and the forces that act on the structure as
// known inputs: actuators/state (ActuatorState: the cylinders' measured forces) or, in ideal-actuator mode
// where no gateway runs, mpc/command (ActuatorCommand: the plant applies the commands directly). With
// --input-source auto, actuators/state is used as soon as one has arrived, mpc/command until then.
// Publishes estimator/state (StateEstimate: the full state x = V x_r, per-state std_dev, the whitened
// residual, solve_us, method) once per control period. It never subscribes plant/truth: --list-topics prints
// exactly the topics it reads and writes, and the tests check it.
//
// Time: a frame with sequence number s is at s sensor periods; a force sample applies from its stamp on, so
// the input of the interval before frame s is the latest force stamped before the frame, or zero when that
// is a command whose valid_until lies before the control tick of the interval (plant_sim's expiry rule,
// README "plant_sim": an expired command is replaced by zero forces until a fresh one). A gap in the
// sequence numbers is filled with all-invalid frames (the estimators predict over it).
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <deque>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "estimator/force_history.hpp"
#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "idl/dds.hpp"
#include "idl/reader_wait_cli.hpp"
#include "idl/realtime.hpp"
#include "idl/sample_checks.hpp"
#include "model/model_identity.hpp"
#include "model/building.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

constexpr auto kPollTimeout = std::chrono::milliseconds(100);
constexpr uint64_t kReportEvery = 100;        // rejected samples: one health event per this many
constexpr double kForceLimitTolerance = 0.0;  // relative; plant_sim's default --limit-tolerance
constexpr int kExitModelMismatch = 3;

// HealthEvent codes published by the estimator on system/health (source "estimator").
enum HealthCode : uint32_t {
  kHealthStarted = 6000,        // info: method, model, window, input source
  kHealthFrameRejected = 6001,  // error: a plant/sensors frame failed its check (idl/sample_checks.hpp)
  kHealthInputRejected = 6002,  // error: an actuators/state or mpc/command sample failed its check
  kHealthModelMismatch = 6003,  // fatal: model/info differs from the estimator's model; it exits with 3
  kHealthFinished = 6004,       // info: summary JSON (estimates, rejected frames and inputs)
  kHealthOutliers = 6005,       // warning: readings the MHE's robust loss down-weighted (spikes)
  kHealthSensorsInvalid = 6006, // warning: readings flagged invalid or lost frames (dropout)
  kHealthSensorsValid = 6007,   // info: every reading valid again for kRecoveryFrames frames
  kHealthJoinedRunning = 6008,  // warning: started in a running loop (a restart): estimates resume at a later t
  kHealthReadersMissing = 6009, // warning: fewer estimator/state readers than --wait-estimate-readers at start
};
constexpr double kOutlierReportPeriod_s = 0.1;  // at most one 6005 per this much simulation time
// The first estimates after a (re)start converge from the initial guess: their down-weighted readings are
// the guess's error, not outliers, and are counted in the summary but not reported as 6005.
constexpr uint64_t kSettlingEstimates = 20;
// Joining a running lockstep loop: how long to wait for the mpc's commands (another participant, whose
// discovery can lag the plant's by seconds on a loaded machine), and the quiet time that ends their history.
constexpr auto kJoinWait = std::chrono::seconds(20);
constexpr auto kJoinHistoryQuiet = std::chrono::milliseconds(100);
constexpr uint64_t kRecoveryFrames = 100;       // consecutive fully valid frames that end a dropout (6007)
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"estimator: moving-horizon estimator (Ceres) or steady-state Kalman filter on DDS"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string method = "mhe";
  std::string loss = "huber";
  std::string input_source = "auto";
  std::string linear_solver = "sparse_normal_cholesky";
  double control_rate_hz = 100.0;
  double sensor_rate_hz = 1000.0;
  double max_duration_s = 0.0;
  double input_wait_ms = 0.0;
  bool list_topics = false;
  hil::estimator::EstimationModelOptions eo;
  hil::estimator::MheOptions mo;
  app.add_option("--building", building, "building file (TOML)");
  app.add_option("--method", method, "kf | mhe")->check(CLI::IsMember({"kf", "mhe"}));
  app.add_option("--window", mo.window, "MHE window, sensor frames");
  app.add_option("--reduced-order", eo.reduced_modes, "kept modes (0: full model)");
  app.add_option("--control-rate-hz", control_rate_hz, "estimates per second");
  app.add_option("--sensor-rate-hz", sensor_rate_hz, "sensor frames per second (the model's sample rate)");
  app.add_option("--process-noise", eo.process_noise_N2s, "PSD of the unknown force on every DOF, N^2 s");
  app.add_option("--robust-loss", loss, "huber | cauchy | none")->check(CLI::IsMember({"huber", "cauchy", "none"}));
  app.add_option("--loss-scale", mo.loss_scale, "robust loss scale in noise standard deviations");
  app.add_option("--linear-solver", linear_solver, "sparse_normal_cholesky | dense_normal_cholesky | dense_qr");
  app.add_option("--input-source", input_source, "auto | actuators | command")
      ->check(CLI::IsMember({"auto", "actuators", "command"}));
  app.add_option("--input-wait-ms", input_wait_ms,
                 "lockstep: wait up to this long for the force input of a frame's control period before using the "
                 "latest one (0: never wait; real time)");
  app.add_option("--max-duration-s", max_duration_s, "stop after this much simulation time (0: run until signalled)");
  app.add_flag("--list-topics", list_topics, "print the topics read and written, then exit");
  hil::dds::ReaderWait reader_wait{.health_code = kHealthReadersMissing};
  hil::dds::add_reader_wait_options(app, reader_wait, "--wait-estimate-readers", "estimator/state",
                                    "the mpc, hil-recorder");
  int rt_priority = 0;
  app.add_option("--rt-priority", rt_priority, hil::rt::kHelp)->check(CLI::Range(0, 99))->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  if (list_topics) {
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kSensors).c_str());
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kActuatorState).c_str());
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kCommand).c_str());
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kModelInfo).c_str());
    std::printf("publishes %s\n", std::string(hil::dds::topics::kEstimate).c_str());
    std::printf("publishes %s\n", std::string(hil::dds::topics::kHealth).c_str());
    return 0;
  }
  try {
    const int frames_per_estimate = static_cast<int>(std::lround(sensor_rate_hz / control_rate_hz));
    if (frames_per_estimate < 1 || std::abs(frames_per_estimate * control_rate_hz - sensor_rate_hz) > 1e-6 * sensor_rate_hz)
      throw std::invalid_argument("--sensor-rate-hz must be a whole multiple of --control-rate-hz");
    if (method == "mhe" && mo.window < frames_per_estimate)
      spdlog::warn("estimator: window {} < {} frames per control period: some frames are never solved", mo.window,
                   frames_per_estimate);
    mo.loss = hil::estimator::parse_robust_loss(loss);
    mo.linear_solver = hil::estimator::parse_linear_solver(linear_solver);
    eo.sample_period_s = 1.0 / sensor_rate_hz;
    const auto model = hil::model::load_model(building);
    const auto em = hil::estimator::make_estimation_model(model, eo);
    auto estimator = hil::estimator::make_estimator(method, em, mo);
    spdlog::info("estimator: {} on '{}': reduced state {} of {}, {} sensors, {} actuators, window {}", method,
                 model.name, em.n(), em.n_full, em.n_sensors(), em.n_inputs(), mo.window);

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    hil::rt::enter_realtime_logged(rt_priority);
    hil::dds::Participant participant("estimator");
    hil::dds::Reader<hil::msg::SensorFrame> sensors(participant, hil::dds::topics::kSensors);
    hil::dds::Reader<hil::msg::ActuatorState> actuators(participant, hil::dds::topics::kActuatorState);
    hil::dds::Reader<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);
    hil::dds::Writer<hil::msg::StateEstimate> out(participant, hil::dds::topics::kEstimate);
    hil::dds::Reader<hil::msg::ModelInfo> model_info(participant, hil::dds::topics::kModelInfo);
    hil::dds::HealthReporter health(participant, "estimator");
    const std::string own_matrix_hash = hil::model::matrix_hash(model);
    bool info_checked = false;
    {
      std::ostringstream s;
      s << method << " on '" << model.name << "': reduced state " << em.n() << " of " << em.n_full << ", "
        << em.n_sensors() << " sensors, " << em.n_inputs() << " actuators, window " << mo.window << ", inputs from "
        << input_source;
      health.report(0, hil::msg::SEVERITY_INFO, kHealthStarted, s.str());
    }
    hil::dds::await_readers(out, reader_wait, health);

    hil::estimator::ForceHistory measured, commanded;
    hil::msg::SensorFrame frame;
    hil::msg::ActuatorState state;
    hil::msg::ActuatorCommand command;
    bool have_seq = false;
    uint64_t next_seq = 0, published = 0, rejected = 0, rejected_inputs = 0;
    // Restart: a new process in a running loop first gets the plant's recent frames (plant/sensors keeps a
    // history for late joiners); the estimates of those ticks were answered by the mpc already (their
    // mpc/command samples are there), so they are computed (the window re-converges on them) but not
    // published again. Once one estimate is published, every later one is.
    bool published_any = false;
    uint64_t suppressed = 0, first_frame_seq = 0;
    // Sensor health: outliers (6005) and invalid readings / lost frames (6006, 6007).
    uint64_t outliers = 0, settling_outliers = 0, estimates_made = 0, invalid_readings = 0, lost_frames = 0,
             valid_run = 0;
    bool degraded = false, any_outlier_report = false;
    uint64_t last_outlier_report_ns = 0;
    const auto sensor_name = [&](int i) {
      return i >= 0 && static_cast<size_t>(i) < model.sensors.size() ? model.sensors[static_cast<size_t>(i)].name
                                                                     : "#" + std::to_string(i);
    };
    const std::vector<double> force_max(model.u_max.data(), model.u_max.data() + model.u_max.size());
    // A rejected sample is reported the first time and then every kReportEvery-th time (counts in the summary).
    const auto reject = [&](uint64_t& count, uint64_t stamp_ns, uint32_t code, const std::string& what) {
      if (count++ % kReportEvery == 0)
        health.report(stamp_ns, hil::msg::SEVERITY_ERROR, code, what + " (" + std::to_string(count) + " so far)");
    };
    const auto accept_state = [&] {
      if (auto why = hil::dds::check_actuator_state(state, static_cast<size_t>(em.n_inputs())))
        reject(rejected_inputs, state.stamp_ns(), kHealthInputRejected, "actuators/state rejected: " + *why);
      else
        measured.add(state.stamp_ns(), state.force_N());
    };
    const auto accept_command = [&] {
      // The limit is checked with the plant's tolerance: a command the plant would refuse is not an input.
      if (auto why = hil::dds::check_actuator_command(command, force_max, kForceLimitTolerance))
        reject(rejected_inputs, command.stamp_ns(), kHealthInputRejected, "mpc/command rejected: " + *why);
      else
        commanded.add(command.stamp_ns(), command.force_N(), command.valid_until_ns());
    };
    const auto drain_inputs = [&] {
      while (actuators.take(state)) accept_state();
      while (commands.take(command)) accept_command();
    };
    const auto control_period_ns = static_cast<uint64_t>(std::llround(1e9 / control_rate_hz));
    const auto input_wait = std::chrono::microseconds(static_cast<int64_t>(input_wait_ms * 1e3));
    uint64_t input_waits_timed_out = 0;
    while (!g_stop) {
      if (hil::msg::ModelInfo info; !info_checked && model_info.take(info)) {
        info_checked = true;
        if (auto why = hil::dds::check_model_info_matches(info, own_matrix_hash, static_cast<size_t>(model.n_state()),
                                                          static_cast<size_t>(em.n_inputs()), em.n_sensors())) {
          health.report(0, hil::msg::SEVERITY_FATAL, kHealthModelMismatch, *why + "; estimator stops");
          health.flush(std::chrono::seconds(2));
          return kExitModelMismatch;
        }
        spdlog::info("estimator: model/info matches this model (matrix hash {})", own_matrix_hash);
      }
      drain_inputs();
      if (!sensors.take(frame, kPollTimeout)) continue;
      drain_inputs();
      if (auto why = hil::dds::check_sensor_frame(frame, static_cast<size_t>(em.n_sensors()))) {
        reject(rejected, frame.stamp_ns(), kHealthFrameRejected, "plant/sensors frame " + std::to_string(frame.seq()) +
                                                                  " rejected: " + *why);
        continue;
      }
      // Joining a running loop in lockstep (the first frame is not frame 0, e.g. after a restart): the mpc's
      // commands (transient local) tell which ticks it has answered; wait for their history before the
      // first estimate, so that no answered tick is estimated and sent again.
      if (!have_seq && frame.stamp_ns() > 0 && input_wait.count() > 0) {
        const auto t_join = std::chrono::steady_clock::now();
        auto last_arrival = t_join;
        bool any = !commanded.empty();
        while (!g_stop) {
          const auto now = std::chrono::steady_clock::now();
          if (any ? now - last_arrival >= kJoinHistoryQuiet : now - t_join >= kJoinWait) break;
          if (commands.take(command, std::chrono::milliseconds(5))) {
            accept_command();
            any = true;
            last_arrival = std::chrono::steady_clock::now();
          }
        }
        spdlog::info("estimator: joined a running loop at frame {} (t = {:.3f} s): mpc/command history up to t = {:.3f} s "
                     "after {:.0f} ms",
                     frame.seq(), hil::dds::stamp_to_s(frame.stamp_ns()), hil::dds::stamp_to_s(commanded.latest_stamp_ns()),
                     std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_join).count());
      }
      const bool use_measured = input_source == "actuators" || (input_source == "auto" && !measured.empty());
      const hil::estimator::ForceHistory& forces = use_measured ? measured : commanded;
      // Lockstep: the input of the frame's period is the sample stamped at the last control tick before the
      // frame. plant_sim publishes the frame only after that sample reached it, so it is on its way here too;
      // waiting for it makes the estimate independent of the arrival order of the two topics.
      const uint64_t tick_ns = frame.stamp_ns() > 0 ? (frame.stamp_ns() - 1) / control_period_ns * control_period_ns : 0;
      if (input_wait.count() > 0 && frame.stamp_ns() > 0) {
        const auto deadline = std::chrono::steady_clock::now() + input_wait;
        while ((forces.empty() || forces.latest_stamp_ns() < tick_ns) && !g_stop) {
          const auto left = deadline - std::chrono::steady_clock::now();
          if (left <= decltype(left)::zero()) {
            ++input_waits_timed_out;
            break;
          }
          const auto slice = std::min<std::chrono::nanoseconds>(left, std::chrono::milliseconds(5));
          if (use_measured ? actuators.take(state, slice) : commands.take(command, slice))
            use_measured ? accept_state() : accept_command();
        }
      }
      hil::estimator::Frame f;
      f.u_N = forces.input_before(frame.stamp_ns(), tick_ns, em.n_inputs());
      if (!have_seq) first_frame_seq = frame.seq();
      // Lost frames: all-invalid frames keep the time grid.
      if (have_seq && frame.seq() > next_seq) {
        lost_frames += frame.seq() - next_seq;
        valid_run = 0;
        if (!degraded) {
          degraded = true;
          health.report(frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthSensorsInvalid,
                        std::to_string(frame.seq() - next_seq) + " plant/sensors frames lost before frame " +
                            std::to_string(frame.seq()) + " (t = " + std::to_string(hil::dds::stamp_to_s(frame.stamp_ns())) +
                            " s): predicted over the gap");
        }
        hil::estimator::Frame gap;
        gap.y = Eigen::VectorXd::Zero(em.n_sensors());
        gap.valid.assign(static_cast<size_t>(em.n_sensors()), false);
        gap.u_N = f.u_N;
        for (uint64_t s = next_seq; s < frame.seq(); ++s) estimator->add_frame(gap);
      }
      if (have_seq && frame.seq() < next_seq) continue;  // old or duplicate
      f.y = Eigen::Map<const Eigen::VectorXd>(frame.values().data(), em.n_sensors());
      f.valid.assign(static_cast<size_t>(em.n_sensors()), true);
      int n_invalid = 0, first_invalid = -1;
      for (int i = 0; i < em.n_sensors(); ++i) {
        const bool ok = (static_cast<size_t>(i) >= frame.valid().size() || frame.valid()[static_cast<size_t>(i)]) &&
                        std::isfinite(f.y(i));
        f.valid[static_cast<size_t>(i)] = ok;
        if (!ok) {
          f.y(i) = 0.0;
          if (n_invalid++ == 0) first_invalid = i;
        }
      }
      invalid_readings += static_cast<uint64_t>(n_invalid);
      if (n_invalid > 0) {
        valid_run = 0;
        if (!degraded) {
          degraded = true;
          health.report(frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthSensorsInvalid,
                        std::to_string(n_invalid) + " of " + std::to_string(em.n_sensors()) +
                            " readings invalid in frame " + std::to_string(frame.seq()) + " (t = " +
                            std::to_string(hil::dds::stamp_to_s(frame.stamp_ns())) + " s; first: " +
                            sensor_name(first_invalid) + "): ignored, the model predicts them");
        }
      } else if (degraded && ++valid_run >= kRecoveryFrames) {
        degraded = false;
        health.report(frame.stamp_ns(), hil::msg::SEVERITY_INFO, kHealthSensorsValid,
                      "every reading valid for " + std::to_string(kRecoveryFrames) + " frames (t = " +
                          std::to_string(hil::dds::stamp_to_s(frame.stamp_ns())) + " s); " +
                          std::to_string(invalid_readings) + " invalid readings and " + std::to_string(lost_frames) +
                          " lost frames so far");
      }
      estimator->add_frame(f);
      have_seq = true;
      next_seq = frame.seq() + 1;
      if (frame.seq() % static_cast<uint64_t>(frames_per_estimate) == 0) {
        const auto e = estimator->estimate();
        ++estimates_made;
        if (e.outliers > 0) {
          outliers += static_cast<uint64_t>(e.outliers);
          if (estimates_made <= kSettlingEstimates) {
            settling_outliers += static_cast<uint64_t>(e.outliers);
          } else if (!any_outlier_report ||
              frame.stamp_ns() >= last_outlier_report_ns + hil::dds::s_to_stamp(kOutlierReportPeriod_s)) {
            any_outlier_report = true;
            last_outlier_report_ns = frame.stamp_ns();
            health.report(frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthOutliers,
                          std::to_string(e.outliers) + " readings down-weighted as outliers in the estimate at t = " +
                              std::to_string(hil::dds::stamp_to_s(frame.stamp_ns())) + " s (worst: " +
                              sensor_name(e.worst_outlier_sensor) + " at " +
                              std::to_string(static_cast<int>(std::lround(e.worst_outlier_sigma))) + " sigma); " +
                              std::to_string(outliers - settling_outliers) + " since the start-up");
          }
        }
        // Restart: an estimate the mpc has answered already (see published_any) is not sent again.
        if (!published_any && !commanded.empty() && commanded.latest_stamp_ns() >= frame.stamp_ns()) {
          ++suppressed;
          continue;
        }
        if (!published_any && frame.stamp_ns() > 0) {
          health.report(frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthJoinedRunning,
                        "joined a running loop: first estimate at t = " +
                            std::to_string(hil::dds::stamp_to_s(frame.stamp_ns())) + " s after " +
                            std::to_string(frame.seq() - first_frame_seq + 1) + " frames from frame " +
                            std::to_string(first_frame_seq) + " (" + std::to_string(suppressed) +
                            " estimates of ticks the mpc had answered not sent)");
        }
        published_any = true;
        hil::msg::StateEstimate msg;
        msg.stamp_ns(frame.stamp_ns());
        // seq = control tick of the stamp: contiguous across a restart of this process, a gap where ticks
        // had no estimate.
        msg.seq(frame.seq() / static_cast<uint64_t>(frames_per_estimate));
        ++published;
        msg.x(std::vector<double>(e.x_full.data(), e.x_full.data() + e.x_full.size()));
        msg.std_dev(std::vector<double>(e.std_dev.data(), e.std_dev.data() + e.std_dev.size()));
        msg.residual(e.residual);
        msg.solve_us(static_cast<uint32_t>(std::lround(e.solve_us)));
        msg.method(method);
        out.write(msg);
      }
      if (max_duration_s > 0.0 && hil::dds::stamp_to_s(frame.stamp_ns()) >= max_duration_s) break;
    }
    health.report(0, hil::msg::SEVERITY_INFO, kHealthFinished,
                  "{\"estimates\":" + std::to_string(published) + ",\"frames_rejected\":" + std::to_string(rejected) +
                      ",\"inputs_rejected\":" + std::to_string(rejected_inputs) +
                      ",\"input_waits_timed_out\":" + std::to_string(input_waits_timed_out) +
                      ",\"estimates_not_sent_after_join\":" + std::to_string(suppressed) +
                      ",\"outliers\":" + std::to_string(outliers) + ",\"outliers_while_settling\":" +
                      std::to_string(settling_outliers) + ",\"invalid_readings\":" +
                      std::to_string(invalid_readings) + ",\"lost_frames\":" + std::to_string(lost_frames) + "}");
    // Every estimate reaches its readers (the recorder) before the writer goes: nothing lost from the record.
    out.wait_for_acknowledgments(std::chrono::seconds(2));
    health.flush(std::chrono::seconds(2));
  } catch (const std::exception& e) {
    spdlog::error("estimator: {}", e.what());
    return 1;
  }
  return 0;
}

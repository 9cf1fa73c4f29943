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
// the input of the interval before frame s is the latest force stamped before the frame. A gap in the
// sequence numbers is filled with all-invalid frames (the estimators predict over it).
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "idl/dds.hpp"
#include "model/building.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

constexpr auto kPollTimeout = std::chrono::milliseconds(100);
constexpr size_t kForceHistory = 64;

struct ForceSample {
  uint64_t stamp_ns = 0;
  Eigen::VectorXd force_N;
};

// Force history from one topic; input_before(stamp) = the latest sample stamped strictly before `stamp`.
class ForceHistory {
 public:
  void add(uint64_t stamp_ns, const std::vector<double>& f) {
    samples_.push_back({stamp_ns, Eigen::Map<const Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size()))});
    while (samples_.size() > kForceHistory) samples_.pop_front();
  }
  bool empty() const { return samples_.empty(); }
  Eigen::VectorXd input_before(uint64_t stamp_ns, int n_inputs) const {
    for (auto it = samples_.rbegin(); it != samples_.rend(); ++it)
      if (it->stamp_ns < stamp_ns) return it->force_N;
    return Eigen::VectorXd::Zero(n_inputs);
  }

 private:
  std::deque<ForceSample> samples_;
};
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
  app.add_option("--max-duration-s", max_duration_s, "stop after this much simulation time (0: run until signalled)");
  app.add_flag("--list-topics", list_topics, "print the topics read and written, then exit");
  CLI11_PARSE(app, argc, argv);

  if (list_topics) {
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kSensors).c_str());
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kActuatorState).c_str());
    std::printf("subscribes %s\n", std::string(hil::dds::topics::kCommand).c_str());
    std::printf("publishes %s\n", std::string(hil::dds::topics::kEstimate).c_str());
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
    hil::dds::Participant participant("estimator");
    hil::dds::Reader<hil::msg::SensorFrame> sensors(participant, hil::dds::topics::kSensors);
    hil::dds::Reader<hil::msg::ActuatorState> actuators(participant, hil::dds::topics::kActuatorState);
    hil::dds::Reader<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);
    hil::dds::Writer<hil::msg::StateEstimate> out(participant, hil::dds::topics::kEstimate);

    ForceHistory measured, commanded;
    hil::msg::SensorFrame frame;
    hil::msg::ActuatorState state;
    hil::msg::ActuatorCommand command;
    bool have_seq = false;
    uint64_t next_seq = 0, published = 0, rejected = 0;
    const auto drain_inputs = [&] {
      while (actuators.take(state))
        if (static_cast<int>(state.force_N().size()) == em.n_inputs()) measured.add(state.stamp_ns(), state.force_N());
      while (commands.take(command))
        if (static_cast<int>(command.force_N().size()) == em.n_inputs())
          commanded.add(command.stamp_ns(), command.force_N());
    };
    while (!g_stop) {
      drain_inputs();
      if (!sensors.take(frame, kPollTimeout)) continue;
      drain_inputs();
      if (static_cast<int>(frame.values().size()) != em.n_sensors()) {
        if (rejected++ == 0)
          spdlog::error("estimator: frame {} has {} values, the model {} sensors; frames rejected", frame.seq(),
                        frame.values().size(), em.n_sensors());
        continue;
      }
      const bool use_measured = input_source == "actuators" || (input_source == "auto" && !measured.empty());
      const ForceHistory& forces = use_measured ? measured : commanded;
      hil::estimator::Frame f;
      f.u_N = forces.input_before(frame.stamp_ns(), em.n_inputs());
      // Lost frames: all-invalid frames keep the time grid.
      if (have_seq && frame.seq() > next_seq) {
        hil::estimator::Frame gap;
        gap.y = Eigen::VectorXd::Zero(em.n_sensors());
        gap.valid.assign(static_cast<size_t>(em.n_sensors()), false);
        gap.u_N = f.u_N;
        for (uint64_t s = next_seq; s < frame.seq(); ++s) estimator->add_frame(gap);
      }
      if (have_seq && frame.seq() < next_seq) continue;  // old or duplicate
      f.y = Eigen::Map<const Eigen::VectorXd>(frame.values().data(), em.n_sensors());
      f.valid.assign(static_cast<size_t>(em.n_sensors()), true);
      for (int i = 0; i < em.n_sensors(); ++i) {
        const bool ok = (static_cast<size_t>(i) >= frame.valid().size() || frame.valid()[static_cast<size_t>(i)]) &&
                        std::isfinite(f.y(i));
        f.valid[static_cast<size_t>(i)] = ok;
        if (!ok) f.y(i) = 0.0;
      }
      estimator->add_frame(f);
      have_seq = true;
      next_seq = frame.seq() + 1;
      if (frame.seq() % static_cast<uint64_t>(frames_per_estimate) == 0) {
        const auto e = estimator->estimate();
        hil::msg::StateEstimate msg;
        msg.stamp_ns(frame.stamp_ns());
        msg.seq(published++);
        msg.x(std::vector<double>(e.x_full.data(), e.x_full.data() + e.x_full.size()));
        msg.std_dev(std::vector<double>(e.std_dev.data(), e.std_dev.data() + e.std_dev.size()));
        msg.residual(e.residual);
        msg.solve_us(static_cast<uint32_t>(std::lround(e.solve_us)));
        msg.method(method);
        out.write(msg);
      }
      if (max_duration_s > 0.0 && hil::dds::stamp_to_s(frame.stamp_ns()) >= max_duration_s) break;
    }
    spdlog::info("estimator: stopped after {} estimates ({} frames rejected)", published, rejected);
  } catch (const std::exception& e) {
    spdlog::error("estimator: {}", e.what());
    return 1;
  }
  return 0;
}

#include "estimator/estimator_options.hpp"

#include <stdexcept>

namespace hil::estimator {

void add_estimator_options(CLI::App& app, EstimatorOptions& o) {
  app.add_option("--building", o.building, "building file (TOML)");
  app.add_option("--method", o.loop.method, "kf | mhe")->check(CLI::IsMember({"kf", "mhe"}));
  app.add_option("--window", o.mhe.window, "MHE window, sensor frames");
  app.add_option("--reduced-order", o.model.reduced_modes, "kept modes (0: full model)");
  app.add_option("--static-correction", o.model.static_correction,
                 "on | off: enrich the kept modes with the actuators' static shapes (model/reduction.hpp; "
                 "needs --truncated-response off)");
  app.add_option("--truncated-response", o.model.truncated_response,
                 "on | off: the truncated modes' response to the known forces, taken off the readings");
  app.add_option("--first-frame-estimate", o.model.first_frame_estimate,
                 "on | off: the first frame's state by least squares over every mode of the full model, the "
                 "truncated modes' state with it (with --truncated-response on; docs/estimator.md \"Model\")");
  app.add_option("--initial-prior", o.initial_prior,
                 "flexibility | uniform: the initial guess's covariance (docs/estimator.md \"Model\")")
      ->check(CLI::IsMember({"flexibility", "uniform"}));
  app.add_option("--control-rate-hz", o.loop.control_rate_hz, "estimates per second");
  app.add_option("--sensor-rate-hz", o.loop.sensor_rate_hz, "sensor frames per second (the model's sample rate)");
  app.add_option("--process-noise", o.model.process_noise_N2s, "PSD of the unknown force on every DOF, N^2 s");
  app.add_option("--robust-loss", o.loss, "huber | cauchy | none")->check(CLI::IsMember({"huber", "cauchy", "none"}));
  app.add_option("--loss-scale", o.mhe.loss_scale, "robust loss scale in noise standard deviations");
  app.add_option("--linear-solver", o.linear_solver, "sparse_normal_cholesky | dense_normal_cholesky | dense_qr")
      ->check(CLI::IsMember({"sparse_normal_cholesky", "dense_normal_cholesky", "dense_qr"}));
  app.add_option("--input-source", o.input_source, "auto | actuators | command")
      ->check(CLI::IsMember({"auto", "actuators", "command"}));
  app.add_option("--input-timing", o.input_timing,
                 "when a force input counts from: stamp | arrival (real time: the frame after the newest frame "
                 "received for actuators/state, the control tick after it for mpc/command, as plant_sim applies "
                 "them) | auto (arrival with --input-wait-ms 0, else stamp)")
      ->check(CLI::IsMember({"auto", "stamp", "arrival"}));
  app.add_option("--input-wait-ms", o.loop.input_wait_ms,
                 "lockstep: wait up to this long for the force input of a frame's control period before using the "
                 "latest one (0: never wait; real time)");
  app.add_option("--gateway-timeout-ms", o.loop.gateway_timeout_ms,
                 "actuators/state from several gateways (actuator_gw --interface): a stamp waits at most this for the "
                 "missing gateways' part, then their cylinders count 0 N (as plant_sim --gateway-timeout-s applies "
                 "them; 0: half of --input-wait-ms)")
      ->check(CLI::NonNegativeNumber);
  // --duration-s like every process; --max-duration-s, its old name, stays an alias.
  app.add_option("--duration-s,--max-duration-s", o.loop.max_duration_s,
                 "stop after this much simulation time (0: run until signalled)");
  add_unknown_load_options(app, o.unknown_load);
  app.add_flag("--list-topics", o.list_topics, "print the topics read and written, then exit");
}

void add_unknown_load_options(CLI::App& app, UnknownLoadCli& o) {
  app.add_option("--unknown-load", o.kind,
                 "none | modes | storeys | ground: unknown-load states estimated with the state "
                 "(docs/estimator.md, \"Unknown loads\")")
      ->check(CLI::IsMember({"none", "modes", "storeys", "ground"}));
  app.add_option("--unknown-load-count", o.count, "modes: the lowest this many modes' forces (0: the default)");
  app.add_option("--unknown-load-direction", o.direction, "storeys (wind): x | y; ground: x | y | z")->check(CLI::IsMember({"x", "y", "z"}));
  app.add_option("--unknown-load-rate-psd", o.rate_psd,
                 "PSD of the noise driving the loads, N^2/s (modes, storeys) or (m/s^2)^2/s (ground); 0: the default");
  app.add_option("--unknown-load-time-constant-s", o.time_constant_s,
                 "> 0: first-order Gauss-Markov loads with this time constant; 0: random walk");
  app.add_option("--unknown-load-truncated-static", o.truncated_static,
                 "on | off: the loads' quasi-static response in the truncated modes, in the state and the readings");
  app.add_option("--unknown-load-initial-std", o.initial_std,
                 "std of the loads at the start, N or m/s^2; 0: the default");
}

EstimationModelOptions::UnknownLoad UnknownLoadCli::resolve() const {
  EstimationModelOptions::UnknownLoad u = unknown_load_defaults(parse_unknown_load(kind));
  if (count != 0) u.count = count;
  if (direction == "x") u.direction = 0;
  else if (direction == "y") u.direction = 1;
  else if (direction == "z") u.direction = 2;
  else throw std::invalid_argument("--unknown-load-direction '" + direction + "': use x, y or z");
  if (rate_psd != 0.0) u.rate_psd = rate_psd;
  if (initial_std != 0.0) u.initial_std = initial_std;
  u.time_constant_s = time_constant_s;
  u.truncated_static = truncated_static;
  return u;
}

}  // namespace hil::estimator

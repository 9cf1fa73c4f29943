#include "estimator/estimator_options.hpp"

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
  app.add_option("--input-wait-ms", o.loop.input_wait_ms,
                 "lockstep: wait up to this long for the force input of a frame's control period before using the "
                 "latest one (0: never wait; real time)");
  // --duration-s like every process; --max-duration-s, its old name, stays an alias.
  app.add_option("--duration-s,--max-duration-s", o.loop.max_duration_s,
                 "stop after this much simulation time (0: run until signalled)");
  app.add_flag("--list-topics", o.list_topics, "print the topics read and written, then exit");
}

}  // namespace hil::estimator

// estimator: the state-estimation process of the loop: options and wiring. The protocol (joining a running loop,
// lost frames, restarts, the force inputs) is EstimatorLoop (estimator/estimator_loop.hpp), its topics are
// EstimatorDdsIo (estimator/estimator_dds_io.hpp), the start-up and end hil::dds::Process (idl/process_startup.hpp).
// It never subscribes plant/truth: --list-topics prints exactly the topics it reads and writes, and the tests
// check it. Exit codes (idl/registry.hpp, hil::exit_code): 0 done, 1 a runtime error, 2 a bad command line or input
// file, 3 model mismatch (estimator/health_codes.hpp).
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "estimator/estimator_dds_io.hpp"
#include "estimator/estimator_loop.hpp"
#include "estimator/estimator_options.hpp"
#include "estimator/mhe.hpp"
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "idl/reader_wait_cli.hpp"
#include "model/building.hpp"
#include "model/model_identity.hpp"

int main(int argc, char** argv) {
  namespace est = hil::estimator;
  hil::init_logging("estimator");  // stderr, SPDLOG_LEVEL (idl/logging.hpp)
  CLI::App app{"estimator: moving-horizon estimator (Ceres) or steady-state Kalman filter on DDS"};
  est::EstimatorOptions opt;  // estimator/estimator_options.hpp
  est::add_estimator_options(app, opt);
  est::EstimatorLoopConfig& lc = opt.loop;
  est::EstimationModelOptions& eo = opt.model;
  est::MheOptions& mo = opt.mhe;
  const std::string& building = opt.building;
  const std::string& input_source = opt.input_source;
  hil::dds::ReaderWait reader_wait{.health_code = est::kHealthReadersMissing};
  hil::dds::add_reader_wait_options(app, reader_wait, "--wait-estimate-readers", "estimator/state",
                                    "the mpc, hil-recorder");
  hil::dds::ProcessOptions po;
  hil::dds::add_process_options(app, po, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  if (opt.list_topics) {
    hil::dds::print_topics(est::EstimatorDdsIo::kSubscribes, est::EstimatorDdsIo::kPublishes);
    return 0;
  }
  return hil::dds::run_process("estimator", [&] {
    const int frames_per_estimate = est::EstimatorLoop::frames_per_estimate(lc.sensor_rate_hz, lc.control_rate_hz);
    if (lc.method == "mhe" && mo.window < frames_per_estimate)
      spdlog::warn("estimator: window {} < {} frames per control period: some frames are never solved", mo.window,
                   frames_per_estimate);
    mo.loss = est::parse_robust_loss(opt.loss);
    mo.linear_solver = est::parse_linear_solver(opt.linear_solver);
    lc.input_source = est::parse_input_source(input_source);
    lc.input_timing = opt.input_timing == "arrival" || (opt.input_timing == "auto" && lc.input_wait_ms <= 0.0)
                          ? est::InputTiming::kArrival
                          : est::InputTiming::kStamp;
    eo.initial_prior = est::parse_initial_prior(opt.initial_prior);
    eo.unknown_load = opt.unknown_load.resolve();
    eo.sample_period_s = 1.0 / lc.sensor_rate_hz;
    const auto model = hil::model::load_model(building);
    const auto em = est::make_estimation_model(model, eo);
    auto estimator = est::make_estimator(lc.method, em, mo);
    for (const auto& s : model.sensors) lc.sensor_names.push_back(s.name);
    lc.force_max_N.assign(model.u_max.data(), model.u_max.data() + model.u_max.size());
    std::string what = fmt::format("{} on '{}': reduced state {} of {}, {} sensors, {} actuators, window {}",
                                   lc.method, model.name, em.n(), em.n_full, em.n_sensors(), em.n_inputs(), mo.window);
    if (em.n_loads) what += fmt::format(", {} unknown-load states ({})", em.n_loads, opt.unknown_load.kind);
    spdlog::info("estimator: {}", what);
    est::EstimatorLoop loop(*estimator, lc);

    hil::dds::Process process("estimator", po);
    est::EstimatorDdsIo io(process, {hil::model::matrix_hash(model), static_cast<size_t>(model.n_state()),
                                     static_cast<size_t>(em.n_inputs()), em.n_sensors()});
    process.report_started(est::kHealthStarted, what + ", inputs from " + input_source);
    process.await_readers(io.estimates(), reader_wait);
    const est::EstimatorSummary summary = loop.run(io);
    if (summary.end == est::EstimatorSummary::End::kModelMismatch) {
      process.flush_health();  // the FATAL event; no summary
      return est::kExitModelMismatch;
    }
    // Every estimate reaches its readers (the recorder) before the writer goes: nothing lost from the record.
    io.estimates().wait_for_acknowledgments(std::chrono::seconds(2));
    process.finish(0, est::kHealthFinished, summary.to_json());
    return 0;
  });
}

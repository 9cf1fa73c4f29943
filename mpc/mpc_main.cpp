// mpc: the energy-optimal MPC process (docs/mpc.md). Options and wiring: the options and their translation
// (mpc/mpc_options.hpp), the model and the controller (mpc/mpc_controller.hpp), the process's start-up and end
// (idl/process_startup.hpp), the topics (mpc/mpc_dds_io.hpp) and the process logic (mpc/mpc_loop.hpp, which
// lists the topics and the rules).
// Exit codes (idl/registry.hpp, hil::exit_code): 0 done, 1 a runtime error, 2 a bad command line or building
// file, 3 (kExitModelMismatch) the plant's model/info differs from this model.
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "model/building.hpp"
#include "mpc/mpc_dds_io.hpp"
#include "mpc/mpc_options.hpp"

int main(int argc, char** argv) {
  using namespace hil::mpc;
  hil::init_logging("mpc");  // stderr, SPDLOG_LEVEL (idl/logging.hpp)
  CLI::App app{"mpc: energy-optimal model predictive control of an adaptive structure over DDS"};
  MpcOptions opt;  // mpc/mpc_options.hpp
  add_mpc_options(app, opt);
  hil::dds::ProcessOptions process_options;
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  hil::dds::install_stop_signals();  // already during the controller's preparation
  const MpcLoopConfig loop_cfg = make_loop_config(opt);

  return hil::dds::run_process("mpc", [&] {
    const hil::model::Building parsed = hil::model::parse_building_file(opt.building);
    const hil::model::PhModel model = hil::model::assemble_model(parsed);
    const MpcConfig cfg = make_mpc_config(opt, parsed, model);
    MpcController controller(model, cfg);  // the OCP's preparation, before DDS
    MpcLoop loop(model, controller, loop_cfg);

    hil::dds::Process process("mpc", process_options);
    DdsMpcIo io(process, model, loop_cfg.state_from_truth);
    const std::string what = describe_mpc(opt, cfg, prediction_has_lag(opt, parsed), controller.n_inputs(),
                                          controller.n_state());
    spdlog::info("mpc: {}", what);
    process.report_started(kHealthMpcStarted, what);
    process.await_readers(io.command_writer(), opt.reader_wait);

    const MpcSummary summary = loop.run(io);
    if (summary.model_mismatch)
      return process.stop_on_model_mismatch(kHealthMpcModelMismatch, *summary.model_mismatch, kExitModelMismatch);
    process.finish(summary.last_answered_ns, kHealthMpcFinished, summary.to_json(), opt.json);
    return 0;
  });
}

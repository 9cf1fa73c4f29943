#pragma once
// The estimator process's command line (estimator/estimator_main.cpp adds the start-up and reader-wait options
// of idl/process_startup.hpp and idl/reader_wait_cli.hpp to it): every option and its default in one place, so
// that tests/estimator/estimator_options_test.cpp parses the same options the process does.
#include <string>

#include <CLI/CLI.hpp>

#include "estimator/estimation_model.hpp"
#include "estimator/estimator_loop.hpp"
#include "estimator/mhe.hpp"

namespace hil::estimator {

// --unknown-load and its parameters (docs/estimator.md "Unknown loads"); resolve() fills what was not given
// with the kind's defaults (unknown_load_defaults, estimator/estimation_model.hpp).
struct UnknownLoadCli {
  std::string kind = "none";       // none | modes | storeys | ground
  int count = 0;                   // 0: the kind's default
  std::string direction = "x";     // storeys: x | y; ground: x | y | z
  double rate_psd = 0.0;           // 0: the kind's default
  double time_constant_s = 0.0;    // 0: random walk
  double initial_std = 0.0;        // 0: the kind's default
  bool truncated_static = true;    // the loads' static share in the truncated modes
  EstimationModelOptions::UnknownLoad resolve() const;  // throws std::invalid_argument
};
void add_unknown_load_options(CLI::App& app, UnknownLoadCli& options);

struct EstimatorOptions {
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string loss = "huber";
  std::string input_source = "auto";
  std::string input_timing = "auto";   // auto | stamp | arrival (EstimatorLoopConfig::input_timing; auto: arrival
                                       // in real time, --input-wait-ms 0)
  std::string linear_solver = "sparse_normal_cholesky";
  std::string initial_prior = "flexibility";  // parse_initial_prior (estimator/estimation_model.hpp)
  bool list_topics = false;
  UnknownLoadCli unknown_load;
  EstimatorLoopConfig loop;
  EstimationModelOptions model;
  MheOptions mhe;
};

// Adds the options to `app`, writing into `options` (which must outlive the parse).
void add_estimator_options(CLI::App& app, EstimatorOptions& options);

}  // namespace hil::estimator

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

struct EstimatorOptions {
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string loss = "huber";
  std::string input_source = "auto";
  std::string linear_solver = "sparse_normal_cholesky";
  std::string initial_prior = "flexibility";  // parse_initial_prior (estimator/estimation_model.hpp)
  bool list_topics = false;
  EstimatorLoopConfig loop;
  EstimationModelOptions model;
  MheOptions mhe;
};

// Adds the options to `app`, writing into `options` (which must outlive the parse).
void add_estimator_options(CLI::App& app, EstimatorOptions& options);

}  // namespace hil::estimator

#pragma once
// The command-line options of a start-up reader wait (hil::dds::ReaderWait, idl/dds.hpp), the same in every
// process that has one: `--wait-<what>-readers N` and `--startup-timeout-s S`. Header-only, for the mains
// (which parse with CLI11).
//   hil::dds::ReaderWait wait{.health_code = 7011};
//   hil::dds::add_reader_wait_options(app, wait, "--wait-command-readers", "mpc/command",
//                                     "plant_sim or actuator_gw, the estimator, hil-recorder");
#include <string>

#include <CLI/CLI.hpp>

#include "idl/dds.hpp"

namespace hil::dds {

inline void add_reader_wait_options(CLI::App& app, ReaderWait& wait, const std::string& option,
                                    const std::string& topic, const std::string& readers) {
  app.add_option(option, wait.count,
                 "before the first " + topic + " sample, wait for this many readers (" + readers + "; 0: no wait)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--startup-timeout-s", wait.timeout_s,
                 "how long " + option + " waits, then warns (health " + std::to_string(wait.health_code) + ")")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
}

}  // namespace hil::dds

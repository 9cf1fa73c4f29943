#pragma once
// The log set-up of every process of the testbench, one call at the top of main (library hil_logging):
// spdlog's default logger becomes a colour sink on stderr named after the process, so that stdout carries
// only results (the --json last line, --list-topics), and SPDLOG_LEVEL is honoured (spdlog's own syntax:
// SPDLOG_LEVEL=debug, or per logger, SPDLOG_LEVEL=plant_sim=debug,warn).
//
//   int main(int argc, char** argv) {
//     hil::init_logging("plant_sim");
//     ...
#include <string>

namespace hil {

void init_logging(const std::string& process_name);

}  // namespace hil

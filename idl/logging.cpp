#include "idl/logging.hpp"

#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace hil {

void init_logging(const std::string& process_name) {
  spdlog::set_default_logger(spdlog::stderr_color_mt(process_name));
  spdlog::cfg::load_env_levels();  // after the logger exists: the levels apply to it (and to later loggers)
}

}  // namespace hil

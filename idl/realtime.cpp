#include "idl/realtime.hpp"

#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include <spdlog/spdlog.h>

namespace hil::rt {

RealtimeResult enter_realtime(int priority) {
  if (priority < 0 || priority > 99)
    throw std::invalid_argument("real-time priority " + std::to_string(priority) + " is outside 0..99");
  RealtimeResult r;
  if (priority == 0) {
    r.message = "normal scheduling (real-time priority 0)";
    return r;
  }
  sched_param param{};
  param.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
    r.ok = false;
    r.message = "SCHED_FIFO priority " + std::to_string(priority) + " refused (" + std::strerror(errno) +
                "; needs root or CAP_SYS_NICE): running with normal scheduling";
    return r;
  }
  r.message = "SCHED_FIFO priority " + std::to_string(priority);
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    r.ok = false;
    r.message += ", but mlockall failed (" + std::string(std::strerror(errno)) + "): memory may page";
    return r;
  }
  r.message += ", memory locked";
  return r;
}

RealtimeResult enter_realtime_logged(int priority) {
  RealtimeResult r = enter_realtime(priority);
  if (priority == 0) return r;
  if (r.ok) spdlog::info("real time: {}", r.message);
  else spdlog::warn("real time: {}", r.message);
  return r;
}

}  // namespace hil::rt

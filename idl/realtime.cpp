#include "idl/realtime.hpp"

#include <sched.h>
#include <dirent.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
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

int set_other_threads_priority(int priority, std::string* error) {
  if (priority < 0 || priority > 99)
    throw std::invalid_argument("thread priority " + std::to_string(priority) + " is outside 0..99");
  const pid_t self = static_cast<pid_t>(::syscall(SYS_gettid));
  DIR* dir = ::opendir("/proc/self/task");
  if (!dir) {
    if (error) *error = std::string("/proc/self/task: ") + std::strerror(errno);
    return -1;
  }
  sched_param param{};
  param.sched_priority = priority;
  const int policy = priority > 0 ? SCHED_FIFO : SCHED_OTHER;
  int changed = 0;
  bool failed = false;
  while (const dirent* e = ::readdir(dir)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    const pid_t tid = static_cast<pid_t>(std::strtol(e->d_name, nullptr, 10));
    if (tid == self) continue;
    // On Linux sched_setscheduler with a thread id changes that thread alone. A thread that ended since the
    // directory was read (ESRCH) is no failure.
    if (::sched_setscheduler(tid, policy, &param) == 0) {
      ++changed;
    } else if (errno != ESRCH) {
      if (error && !failed) *error = "thread " + std::to_string(tid) + ": " + std::strerror(errno);
      failed = true;
    }
  }
  ::closedir(dir);
  return failed ? -1 : changed;
}

RealtimeResult enter_realtime_logged(int priority) {
  RealtimeResult r = enter_realtime(priority);
  if (priority == 0) return r;
  if (r.ok) spdlog::info("real time: {}", r.message);
  else spdlog::warn("real time: {}", r.message);
  return r;
}

}  // namespace hil::rt

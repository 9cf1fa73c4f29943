// idl/realtime.hpp: --rt-priority of the loop's processes. The real call runs in a forked child (the test
// process itself must not become a SCHED_FIFO task); without the privilege (EPERM) it must fail with a
// message and leave normal scheduling, which the test accepts as a skip of the privileged part.
#include <gtest/gtest.h>

#include <sched.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <thread>

#include "idl/realtime.hpp"

namespace {

long vm_locked_kB() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmLck:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

TEST(Realtime, PriorityZeroChangesNothingAndOutOfRangeIsRejected) {
  const int before = sched_getscheduler(0);
  const auto r = hil::rt::enter_realtime(0);
  EXPECT_TRUE(r.ok);
  EXPECT_NE(r.message.find("normal scheduling"), std::string::npos) << r.message;
  EXPECT_EQ(sched_getscheduler(0), before);
  EXPECT_THROW(hil::rt::enter_realtime(100), std::invalid_argument);
  EXPECT_THROW(hil::rt::enter_realtime(-1), std::invalid_argument);
}

// Runs `body` in a forked child (the test process itself must not become a SCHED_FIFO task; the child has the
// calling thread only) and returns its exit code, body's return value; -1 when the fork failed or the child
// did not exit normally.
int exit_code_in_child(const std::function<int()>& body) {
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) _exit(body());
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

TEST(Realtime, SetsFifoPriorityAndLocksMemoryInAChild) {
#if defined(HIL_ASAN_BUILD)  // CMakeLists.txt, HIL_SANITIZE_ADDRESS
  GTEST_SKIP() << "mlockall would lock AddressSanitizer's shadow memory";
#else
  const int code = exit_code_in_child([] {
    const auto r = hil::rt::enter_realtime(10);
    if (!r.ok) return r.message.find("refused") != std::string::npos ? 3 : 4;
    sched_param p{};
    sched_getparam(0, &p);
    if (sched_getscheduler(0) != SCHED_FIFO) return 5;
    if (p.sched_priority != 10) return 6;
    if (vm_locked_kB() <= 0) return 7;
    if (r.message.find("SCHED_FIFO priority 10") == std::string::npos) return 8;
    return 0;
  });
  if (code == 3) GTEST_SKIP() << "no privilege for SCHED_FIFO here (EPERM): the refusal was reported";
  EXPECT_EQ(code, 0) << "-1: no normal exit, 4: failed without a reason, 5: not SCHED_FIFO, 6: wrong priority, "
                        "7: memory not locked, 8: message";
#endif
}

// --dds-rt-priority: the other threads move, the caller keeps its own; in a child as above (the one thread it
// makes is the only "other" one).
TEST(Realtime, OtherThreadsMoveAndTheCallerKeepsItsPriority) {
#if defined(HIL_ASAN_BUILD)
  GTEST_SKIP() << "mlockall would lock AddressSanitizer's shadow memory";
#else
  EXPECT_THROW(hil::rt::set_other_threads_priority(100), std::invalid_argument);
  const int code = exit_code_in_child([] {
    if (!hil::rt::enter_realtime(10).ok) return 3;
    std::atomic<pid_t> tid{0};
    std::atomic<bool> done{false};
    std::thread worker([&] {  // inherits SCHED_FIFO 10, as a Fast DDS thread made after enter_realtime does
      tid = static_cast<pid_t>(::syscall(SYS_gettid));
      while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    });
    while (tid == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const auto check = [&] {
      sched_param p{};
      if (sched_getscheduler(tid) != SCHED_FIFO) return 4;
      if (hil::rt::set_other_threads_priority(0) != 1) return 5;
      if (sched_getscheduler(tid) != SCHED_OTHER) return 6;
      if (sched_getscheduler(0) != SCHED_FIFO || sched_getparam(0, &p) != 0 || p.sched_priority != 10) return 7;
      if (hil::rt::set_other_threads_priority(5) != 1) return 8;
      if (sched_getscheduler(tid) != SCHED_FIFO || sched_getparam(tid, &p) != 0 || p.sched_priority != 5) return 9;
      return 0;
    };
    const int result = check();
    done = true;
    worker.join();
    return result;
  });
  if (code == 3) GTEST_SKIP() << "no privilege for SCHED_FIFO here (EPERM)";
  EXPECT_EQ(code, 0) << "-1: no normal exit, 4: the thread did not inherit SCHED_FIFO, 5: not one thread "
                        "changed, 6: not normal scheduling, 7: the caller's priority changed, 8/9: SCHED_FIFO 5 "
                        "not set";
#endif
}

}  // namespace

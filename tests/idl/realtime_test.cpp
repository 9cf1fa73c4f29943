// idl/realtime.hpp: --rt-priority of the loop's processes. The real call runs in a forked child (the test
// process itself must not become a SCHED_FIFO task); without the privilege (EPERM) it must fail with a
// message and leave normal scheduling, which the test accepts as a skip of the privileged part.
#include <gtest/gtest.h>

#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sys/syscall.h>

#include <atomic>
#include <fstream>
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

TEST(Realtime, SetsFifoPriorityAndLocksMemoryInAChild) {
#if defined(HIL_ASAN_BUILD)  // CMakeLists.txt, HIL_SANITIZE_ADDRESS
  GTEST_SKIP() << "mlockall would lock AddressSanitizer's shadow memory";
#else
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const auto r = hil::rt::enter_realtime(10);
    if (!r.ok) _exit(r.message.find("refused") != std::string::npos ? 3 : 4);
    sched_param p{};
    sched_getparam(0, &p);
    if (sched_getscheduler(0) != SCHED_FIFO) _exit(5);
    if (p.sched_priority != 10) _exit(6);
    if (vm_locked_kB() <= 0) _exit(7);
    if (r.message.find("SCHED_FIFO priority 10") == std::string::npos) _exit(8);
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  const int code = WEXITSTATUS(status);
  if (code == 3) GTEST_SKIP() << "no privilege for SCHED_FIFO here (EPERM): the refusal was reported";
  EXPECT_EQ(code, 0) << "4: failed without a reason, 5: not SCHED_FIFO, 6: wrong priority, 7: memory not locked, "
                        "8: message";
#endif
}

// --dds-rt-priority: the other threads move, the caller keeps its own; in a child as above (the forked child has
// the calling thread only, so the one thread it makes is the only "other" one).
TEST(Realtime, OtherThreadsMoveAndTheCallerKeepsItsPriority) {
#if defined(HIL_ASAN_BUILD)
  GTEST_SKIP() << "mlockall would lock AddressSanitizer's shadow memory";
#else
  EXPECT_THROW(hil::rt::set_other_threads_priority(100), std::invalid_argument);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (!hil::rt::enter_realtime(10).ok) _exit(3);
    std::atomic<pid_t> tid{0};
    std::atomic<bool> done{false};
    std::thread worker([&] {  // inherits SCHED_FIFO 10, as a Fast DDS thread made after enter_realtime does
      tid = static_cast<pid_t>(::syscall(SYS_gettid));
      while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    });
    while (tid == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    int code = 0;
    sched_param p{};
    if (sched_getscheduler(tid) != SCHED_FIFO) code = 4;
    std::string error;
    if (!code && hil::rt::set_other_threads_priority(0, &error) != 1) code = 5;
    if (!code && sched_getscheduler(tid) != SCHED_OTHER) code = 6;
    if (!code && (sched_getscheduler(0) != SCHED_FIFO || sched_getparam(0, &p) != 0 || p.sched_priority != 10)) code = 7;
    if (!code && hil::rt::set_other_threads_priority(5, &error) != 1) code = 8;
    if (!code && (sched_getscheduler(tid) != SCHED_FIFO || sched_getparam(tid, &p) != 0 || p.sched_priority != 5))
      code = 9;
    done = true;
    worker.join();
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  const int code = WEXITSTATUS(status);
  if (code == 3) GTEST_SKIP() << "no privilege for SCHED_FIFO here (EPERM)";
  EXPECT_EQ(code, 0) << "4: the thread did not inherit SCHED_FIFO, 5: not one thread changed, 6: not normal "
                        "scheduling, 7: the caller's priority changed, 8/9: SCHED_FIFO 5 not set";
#endif
}

}  // namespace

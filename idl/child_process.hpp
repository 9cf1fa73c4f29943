#pragma once
// hil::proc::ChildProcess: a child process started with fork/exec in its own process group, its stdout and
// stderr captured in a file (optionally a pipe to its stdin), waited for with a timeout, killed (SIGKILL to its
// process group) if still running when destroyed. For the programs that drive the project's processes from
// outside (bench_gateway) and for the multi-process tests (tests/support/child_process.hpp). Header only, POSIX.
#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace hil::proc {

class ChildProcess {
 public:
  ChildProcess(std::vector<std::string> argv, std::map<std::string, std::string> env = {},
               std::string log_file = "", bool pipe_stdin = false)
      : argv_(std::move(argv)) {
    int in_pipe[2] = {-1, -1};
    if (pipe_stdin && ::pipe(in_pipe) != 0) throw std::runtime_error("pipe failed");
    if (log_file.empty()) log_file = "/tmp/hil_child_" + std::to_string(::getpid()) + "_" + std::to_string(counter()++) + ".log";
    log_file_ = log_file;
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      ::setpgid(0, 0);
      if (pipe_stdin) { ::dup2(in_pipe[0], 0); ::close(in_pipe[0]); ::close(in_pipe[1]); }
      int fd = ::open(log_file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) { ::dup2(fd, 1); ::dup2(fd, 2); ::close(fd); }
      for (auto& [k, v] : env) ::setenv(k.c_str(), v.c_str(), 1);
      std::vector<char*> args;
      for (auto& a : argv_) args.push_back(a.data());
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    if (pipe_stdin) { ::close(in_pipe[0]); stdin_fd_ = in_pipe[1]; }
  }
  // Writes to the child's stdin (only with pipe_stdin); false if the pipe is closed.
  bool write_stdin(const std::string& text) {
    if (stdin_fd_ < 0) return false;
    return ::write(stdin_fd_, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  }
  void close_stdin() { if (stdin_fd_ >= 0) { ::close(stdin_fd_); stdin_fd_ = -1; } }
  ~ChildProcess() {
    close_stdin();
    if (running()) { ::kill(-pid_, SIGKILL); ::kill(pid_, SIGKILL); int st; ::waitpid(pid_, &st, 0); }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool running() {
    if (exited_) return false;
    int st = 0;
    pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) { record(st); return false; }
    return true;
  }
  // Waits for exit; returns the exit code, or -1 on timeout, or 128+signal when killed by a signal.
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (running()) {
      if (std::chrono::steady_clock::now() > deadline) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return exit_code_;
  }
  void signal(int sig) { if (running()) ::kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  std::string output() const {
    std::ifstream f(log_file_);
    std::stringstream ss; ss << f.rdbuf();
    return ss.str();
  }

 private:
  static int& counter() { static int c = 0; return c; }
  void record(int st) {
    exited_ = true;
    exit_code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  std::vector<std::string> argv_;
  std::string log_file_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int exit_code_ = -1;
  int stdin_fd_ = -1;
};

}  // namespace hil::proc

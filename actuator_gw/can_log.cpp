// can_log: the bus log, in candump's log format, with a few system calls per batch of frames instead of one
// or two per frame (candump's).
//
//   can_log IFACE... [--rcvbuf BYTES] [--read-ms 20] [--flush-ms 100] [--stats FILE]
//
// One raw socket per interface (actuator_gw/socketcan_transport.hpp) that receives every data frame (standard,
// extended, remote: the kernel's default filter, candump's 0:0) and every error frame (CAN_RAW_ERR_FILTER with
// CAN_ERR_MASK, candump's #FFFFFFFF), with the kernel's receive stamp (SO_TIMESTAMPNS). Each line is what
// `candump -L` writes (actuator_gw/can_log_format.hpp); the file's readers are deploy/launcher/hil/buslog.py's.
//
// Why: in the user-mode guest every system call traps into the host (about 0.1 ms). candump -L reads each
// frame with its own recvmsg() and flushes stdout after it: about 11 000 system calls a second at a real-time
// run's 5700 frames/s, taken from the rig's processes (docs/rig-guest.md, "Soak with the bus"). can_log
// sleeps read_ms between reads, so that frames gather in the socket's receive buffer, then takes them all with
// recvmmsg() (64 a call) and writes the lines with one write() every flush_ms (of the frames' stamps) or when
// the bus is idle: about 4 system calls per read_ms.
//
// Nothing is dropped silently: the receive buffer is --rcvbuf bytes (SO_RCVBUFFORCE as root, else SO_RCVBUF up
// to net.core.rmem_max; candump -r), so that a logger held off by the rig's processes (it runs at nice 19)
// catches up later; what the kernel still drops for a full buffer it counts (SO_RXQ_OVFL, and SO_MEMINFO at the
// end), and can_log reports it. An interface that goes down is kept (candump -D: the fault can_down brings it up
// again); one deleted and re-created is reopened. SIGTERM or SIGINT: it reads what the socket still holds,
// writes everything, prints its summary on stderr (frames, drops, receive buffer, CPU seconds) and, with
// --stats FILE, the same as JSON ({"frames", "dropped", "rcvbuf_bytes", "cpu_s", "errors"}), and exits 0.
#include <errno.h>
#include <linux/can.h>
#include <signal.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <memory>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_log_format.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/version.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

// Writes all of `buf` to fd 1; false on an error other than EINTR (the log's reader is gone or the disk full).
bool write_all(std::string& buf) {
  std::size_t done = 0;
  while (done < buf.size()) {
    const ssize_t n = ::write(1, buf.data() + done, buf.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      std::perror("can_log: write");
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  buf.clear();
  return true;
}

void sleep_ns(int64_t ns) {
  if (ns <= 0) return;
  struct timespec ts{static_cast<time_t>(ns / 1000000000LL), static_cast<long>(ns % 1000000000LL)};
  ::nanosleep(&ts, nullptr);  // a signal ends it early: the loop then sees g_stop
}

double cpu_seconds() {
  struct rusage ru{};
  ::getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"can_log: every CAN frame (and error frame) of the interfaces in candump's log format on stdout, "
               "read in batches (see the file's header)"};
  std::vector<std::string> ifaces;
  int rcvbuf = 64 << 20;
  double read_ms = 20.0, flush_ms = 100.0;
  std::string stats_file;
  app.add_option("interfaces", ifaces, "CAN interfaces (e.g. vcan0)")->required();
  app.add_option("--rcvbuf", rcvbuf, "socket receive buffer in bytes (as candump -r)")->check(CLI::PositiveNumber);
  app.add_option("--read-ms", read_ms, "sleep this long after a read, so that frames gather in the socket")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--flush-ms", flush_ms, "write the lines at least this often (of the frames' stamps)")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--stats", stats_file, "write the end-of-run counts to this file as JSON");
  app.set_version_flag("--version", hil::version_line("can_log"));
  CLI11_PARSE(app, argc, argv);

  struct sigaction sa{};
  sa.sa_handler = on_signal;  // no SA_RESTART: ppoll and nanosleep return at once
  ::sigemptyset(&sa.sa_mask);
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  hil::can::SocketCanTransport::Options opt;
  opt.error_frames = true;
  opt.error_mask = CAN_ERR_MASK;
  opt.rcvbuf_bytes = rcvbuf;
  opt.count_rx_drops = true;
  std::unique_ptr<hil::can::SocketCanTransport> bus;
  try {
    bus = std::make_unique<hil::can::SocketCanTransport>(ifaces, opt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "can_log: %s\n", e.what());
    return 1;
  }
  std::size_t width = 0;  // candump pads the names to the longest (one interface: none)
  for (const auto& n : ifaces) width = std::max(width, n.size());
  if (ifaces.size() == 1) width = 0;

  const int64_t read_ns = static_cast<int64_t>(read_ms * 1e6);
  const int64_t flush_ns = static_cast<int64_t>(flush_ms * 1e6);
  constexpr std::size_t kWriteAt = 1 << 20;  // bytes: write at once beyond this
  std::string buf;
  buf.reserve(kWriteAt + 4096);
  uint64_t frames = 0, errors = 0;
  int64_t written_until = 0;  // stamp of the last frame written
  bool reopen = false, ok = true;
  std::vector<hil::can::TransportError> errs;
  auto report_errors = [&] {
    for (const auto& e : errs) {
      ++errors;
      std::fprintf(stderr, "can_log: %s\n", e.text.c_str());
      if (e.errno_value == ENODEV) reopen = true;
    }
    errs.clear();
  };
  auto take = [&](const std::vector<hil::can::ReceivedFrame>& got) {
    for (const auto& r : got) {
      const int64_t t = r.rx_stamp_ns != 0 ? r.rx_stamp_ns : hil::can::SocketCanTransport::realtime_now_ns();
      hil::can::append_candump_line(buf, t, bus->interface_name(r.interface_index), r.frame, width);
      if (written_until == 0) written_until = t;
      if (t - written_until >= flush_ns || buf.size() >= kWriteAt) {
        ok = write_all(buf) && ok;
        written_until = t;
      }
    }
    frames += got.size();
  };

  while (!g_stop && ok) {
    if (reopen) {  // an interface was deleted: reopen it once it exists again (as often as the loop turns)
      reopen = bus->maintain().empty();
    }
    const auto got = bus->receive(std::max<int64_t>(flush_ns, 1000000), &errs);
    report_errors();
    take(got);
    if (got.empty()) {  // idle (or a signal): write what is there
      if (!buf.empty()) ok = write_all(buf) && ok;
      continue;
    }
    sleep_ns(read_ns);
  }
  // The end: what the socket still holds, then everything out.
  for (int rounds = 0; rounds < 100000; ++rounds) {
    const auto got = bus->receive(0, &errs);
    report_errors();
    if (got.empty()) break;
    take(got);
  }
  if (!buf.empty()) ok = write_all(buf) && ok;
  bus->refresh_rx_drops();
  uint64_t dropped = 0;
  int rcv = -1;
  for (std::size_t i = 0; i < bus->size(); ++i) {
    dropped += bus->rx_stats(i).dropped;
    rcv = std::max(rcv, bus->rx_stats(i).rcvbuf_bytes);
  }
  const double cpu = cpu_seconds();
  std::string names;
  for (const auto& n : ifaces) names += (names.empty() ? "" : ",") + n;
  std::fprintf(stderr,
               "can_log %s: %llu frames logged, %llu dropped by the kernel (receive buffer full, SO_RXQ_OVFL), "
               "receive buffer %d bytes, %llu socket errors, %.3f s CPU\n",
               names.c_str(), static_cast<unsigned long long>(frames), static_cast<unsigned long long>(dropped),
               rcv, static_cast<unsigned long long>(errors), cpu);
  if (!stats_file.empty()) {
    if (FILE* f = std::fopen(stats_file.c_str(), "w")) {
      std::fprintf(f,
                   "{\"interfaces\": \"%s\", \"frames\": %llu, \"dropped\": %llu, \"rcvbuf_bytes\": %d, "
                   "\"errors\": %llu, \"cpu_s\": %.3f}\n",
                   names.c_str(), static_cast<unsigned long long>(frames), static_cast<unsigned long long>(dropped),
                   rcv, static_cast<unsigned long long>(errors), cpu);
      std::fclose(f);
    } else {
      std::perror(("can_log: " + stats_file).c_str());
    }
  }
  return ok ? 0 : 1;
}

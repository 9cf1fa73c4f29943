// can_flood: foreign traffic at a given share of a CAN bus's bit rate, for the fault can_flood.
//
//   can_flood IFACE [--duration-s 1] [--load-percent 100] [--bitrate 1000000] [--frames-per-s N] [--seed 1]
//             [--batch-ms 2] [--started-file PATH]
//
// Random standard frames (11-bit id 0x000-0x7FF, DLC 0-8, random data; seeded), paced so that their bits on
// the wire (frame_bits_on_wire, worst-case stuffing) fill load_percent of the bit rate: every batch_ms the
// frames owed since the start go out with one sendmmsg() (MSG_DONTWAIT; what the kernel refuses is counted,
// never retried). A vcan delivers any rate at once; a real bus is the limit the rate stands for (random
// frames average about 95 bits: about 10 500 frames/s at 1 Mbit/s). One system call per batch, not one per
// frame (cangen's): in the user-mode guest a system call costs about 0.1 ms, so cangen -g 0 reaches only a few
// thousand frames/s there and takes the rig's CPU to do it, which a foreign node on a real bus does not.
// The socket receives nothing (an empty CAN_RAW_FILTER). At the end (duration, SIGTERM or SIGINT) it prints
// one line: frames sent and refused, their rate and the bus load they stand for. --frames-per-s N paces by
// frames instead (N a second, whatever their length; the launcher's can_flood with a gap: 1000 / gap_ms).
// --started-file PATH: created once the first frames are out (the launcher times the fault from then: a
// process start in the user-mode guest takes 100-300 ms).
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <signal.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_frame.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int64_t now_ns() {
  struct timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"can_flood: random standard CAN frames at a share of the bus's bit rate (see the file's header)"};
  std::string iface;
  double duration_s = 1.0, load_percent = 100.0, bitrate = 1e6, batch_ms = 2.0, frames_per_s = 0.0;
  uint32_t seed = 1;
  std::string started_file;
  app.add_option("interface", iface, "CAN interface (e.g. vcan0)")->required();
  app.add_option("--duration-s", duration_s, "flood this long (wall seconds; 0: until SIGTERM)")->check(CLI::NonNegativeNumber);
  app.add_option("--load-percent", load_percent, "share of the bit rate the frames fill")->check(CLI::Range(0.0, 100.0));
  app.add_option("--bitrate", bitrate, "the bus's bit rate (bit/s)")->check(CLI::PositiveNumber);
  app.add_option("--frames-per-s", frames_per_s, "pace by frames instead of bits (0: by --load-percent)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--seed", seed, "seed of the random frames");
  app.add_option("--started-file", started_file, "create this file once the first frames are out");
  app.add_option("--batch-ms", batch_ms, "one sendmmsg() per this many ms")->check(CLI::Range(0.1, 100.0));
  CLI11_PARSE(app, argc, argv);

  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    std::fprintf(stderr, "can_flood: socket(AF_CAN): %s\n", std::strerror(errno));
    return 1;
  }
  ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0);  // receive nothing
  const unsigned ifindex = ::if_nametoindex(iface.c_str());
  if (ifindex == 0) {
    std::fprintf(stderr, "can_flood: no CAN interface %s\n", iface.c_str());
    return 1;
  }
  struct sockaddr_can addr;
  std::memset(&addr, 0, sizeof addr);
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (::bind(fd, reinterpret_cast<struct sockaddr*>(&addr), sizeof addr) != 0) {
    std::fprintf(stderr, "can_flood: bind %s: %s\n", iface.c_str(), std::strerror(errno));
    return 1;
  }
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);

  std::mt19937 rng(seed);
  std::uniform_int_distribution<uint32_t> id_dist(0, hil::can::kMaxStandardId), dlc_dist(0, 8), byte_dist(0, 255);
  const double bits_per_ns = load_percent / 100.0 * bitrate * 1e-9;
  const int64_t batch_ns = static_cast<int64_t>(batch_ms * 1e6);
  constexpr std::size_t kMaxBatch = 1024;
  std::vector<struct can_frame> frames(kMaxBatch);
  std::vector<struct iovec> iov(kMaxBatch);
  std::vector<struct mmsghdr> msgs(kMaxBatch);
  uint64_t sent = 0, refused = 0, calls = 0;
  double bits_sent = 0.0;
  struct can_frame next;  // the next frame owed (its bits count once it goes out)
  auto draw = [&](struct can_frame& k) {
    std::memset(&k, 0, sizeof k);
    k.can_id = id_dist(rng);
    k.len = static_cast<uint8_t>(dlc_dist(rng));
    for (unsigned i = 0; i < k.len; ++i) k.data[i] = static_cast<uint8_t>(byte_dist(rng));
  };
  auto bits_of = [](const struct can_frame& k) {
    hil::can::CanFrame f;
    f.id = k.can_id;
    f.dlc = k.len;
    return static_cast<double>(hil::can::frame_bits_on_wire(f));
  };
  draw(next);
  const int64_t t0 = now_ns();
  const int64_t t_end = duration_s > 0 ? t0 + static_cast<int64_t>(duration_s * 1e9) : 0;
  int64_t wake = t0;
  while (!g_stop) {
    const int64_t t = now_ns();
    if (t_end > 0 && t >= t_end) break;
    const double owed_bits = bits_per_ns * static_cast<double>(t - t0);
    const double owed_frames = frames_per_s * 1e-9 * static_cast<double>(t - t0);
    auto owed = [&](std::size_t n, double batch_bits) {
      return frames_per_s > 0 ? static_cast<double>(sent + n) + 1.0 <= owed_frames
                              : bits_sent + batch_bits + bits_of(next) <= owed_bits;
    };
    std::size_t n = 0;
    double batch_bits = 0.0;
    while (n < kMaxBatch && owed(n, batch_bits)) {
      batch_bits += bits_of(next);
      frames[n] = next;
      iov[n] = {&frames[n], sizeof frames[n]};
      std::memset(&msgs[n], 0, sizeof msgs[n]);
      msgs[n].msg_hdr.msg_iov = &iov[n];
      msgs[n].msg_hdr.msg_iovlen = 1;
      ++n;
      draw(next);
    }
    if (n > 0) {
      const int r = ::sendmmsg(fd, msgs.data(), static_cast<unsigned>(n), MSG_DONTWAIT);
      ++calls;
      const std::size_t ok = r > 0 ? static_cast<std::size_t>(r) : 0;
      for (std::size_t i = 0; i < ok; ++i) bits_sent += bits_of(frames[i]);
      sent += ok;
      if (ok > 0 && !started_file.empty()) {
        if (FILE* f = std::fopen(started_file.c_str(), "w")) std::fclose(f);
        started_file.clear();
      }
      // What the kernel refused (tx queue full) is dropped: its bits stay owed, so the rate holds on average.
      refused += n - ok;
    }
    wake += batch_ns;
    if (wake < t) wake = t + batch_ns;  // late: no burst to catch up beyond the bits owed
    struct timespec ts{static_cast<time_t>(wake / 1000000000LL), static_cast<long>(wake % 1000000000LL)};
    ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
  const double s = static_cast<double>(now_ns() - t0) * 1e-9;
  std::printf("can_flood %s: %llu frames sent, %llu refused, in %.3f s: %.0f frames/s, %.1f %% of %.0f bit/s, "
              "%llu sendmmsg calls\n",
              iface.c_str(), static_cast<unsigned long long>(sent), static_cast<unsigned long long>(refused), s,
              s > 0 ? static_cast<double>(sent) / s : 0.0, s > 0 ? 100.0 * bits_sent / (bitrate * s) : 0.0, bitrate,
              static_cast<unsigned long long>(calls));
  std::fflush(stdout);
  ::close(fd);
  return 0;
}

// The far end of the DDS Security tests: a separate process that tries to publish mpc/command as participant
// --name, with whatever HIL_DDS_SECURITY_DIR its environment has (unset or empty: security off).
//
//   sec_peer --name sec_mpc_writer --seq-base 1000000 --duration-s 5 [--force-N 1234,-1234,1234]
//
// It writes one ActuatorCommand every --period-ms with seq = seq-base, seq-base + 1, ... for --duration-s,
// forces --force-N (default 1,-1), stamped with its own clock since start (ns) and valid for --valid-for-s.
// When the writer is refused (permissions do not allow the topic) it logs the error, reports it as a
// HealthEvent on system/health (source = --name, severity ERROR, code hil::dds::kHealthWriterDenied), keeps that
// event available for --duration-s and exits 3. Exit 4: the participant itself could not be created.
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <stdexcept>
#include <string>
#include <sstream>
#include <thread>
#include <vector>

#include "idl/dds.hpp"

namespace {
constexpr int kExitWriterDenied = 3;
constexpr int kExitNoParticipant = 4;
constexpr int kExitUsage = 2;
}  // namespace

int main(int argc, char** argv) {
  std::string name;
  uint64_t seq_base = 0;
  double duration_s = 5.0;
  int period_ms = 20;
  double valid_for_s = 0.5;
  std::vector<double> force_N{1.0, -1.0};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--name" && i + 1 < argc) name = argv[++i];
    else if (a == "--seq-base" && i + 1 < argc) seq_base = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--duration-s" && i + 1 < argc) duration_s = std::atof(argv[++i]);
    else if (a == "--period-ms" && i + 1 < argc) period_ms = std::atoi(argv[++i]);
    else if (a == "--valid-for-s" && i + 1 < argc) valid_for_s = std::atof(argv[++i]);
    else if (a == "--force-N" && i + 1 < argc) {
      force_N.clear();
      std::stringstream list(argv[++i]);
      for (std::string item; std::getline(list, item, ',');) force_N.push_back(std::atof(item.c_str()));
    }
    else { std::cerr << "sec_peer: unknown argument '" << a << "' (see tests/security/sec_peer.cpp)\n"; return kExitUsage; }
  }
  if (name.empty()) { std::cerr << "sec_peer: --name is required\n"; return kExitUsage; }
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + std::chrono::duration<double>(duration_s);

  std::unique_ptr<hil::dds::Participant> participant;
  try {
    participant = std::make_unique<hil::dds::Participant>(name);
  } catch (const std::exception& e) {
    std::cerr << "sec_peer: no participant: " << e.what() << "\n";
    return kExitNoParticipant;
  }
  std::cout << "sec_peer: participant '" << name << "' security "
            << (participant->secure() ? participant->security_dir() : std::string("off")) << std::endl;
  try {
    hil::dds::Writer<hil::msg::ActuatorCommand> commands(*participant, hil::dds::topics::kCommand);
    std::cout << "sec_peer: writer of " << hil::dds::topics::kCommand << " created" << std::endl;
    uint64_t seq = seq_base;
    while (std::chrono::steady_clock::now() < deadline) {
      hil::msg::ActuatorCommand cmd;
      const auto stamp_ns = static_cast<uint64_t>(
          std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start).count());
      cmd.stamp_ns(stamp_ns);
      cmd.valid_until_ns(stamp_ns + static_cast<uint64_t>(valid_for_s * 1e9));
      cmd.seq(seq++);
      cmd.force_N(force_N);
      commands.write(cmd);
      std::this_thread::sleep_for(std::chrono::milliseconds(period_ms));
    }
    std::cout << "sec_peer: wrote " << (seq - seq_base) << " commands, matched readers " << commands.matched()
              << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "sec_peer: writer refused: " << e.what() << std::endl;
    hil::dds::Writer<hil::msg::HealthEvent> health(*participant, hil::dds::topics::kHealth);
    hil::msg::HealthEvent event;
    event.source(name);
    event.severity(hil::msg::SEVERITY_ERROR);
    event.code(hil::dds::kHealthWriterDenied);
    event.text(e.what());
    health.write(event);
    std::this_thread::sleep_until(deadline);  // transient local: the event stays readable until we go
    return kExitWriterDenied;
  }
}

// The far end of the DDS round-trip test: a separate process that takes every sample of every topic type
// on test/in/<Type> and writes it back unchanged on test/out/<Type>, until it has echoed --count samples of
// each type or --timeout-s has passed. Exit status 0 only if all were echoed.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include "idl/dds.hpp"

namespace {
template <class T>
struct Echo {
  Echo(hil::dds::Participant& p, const std::string& type)
      : in(p, "test/in/" + type), out(p, "test/out/" + type) {}
  bool pump() {
    // The echo is volatile: echo only once our writer has matched the test's reader, or it would be lost.
    if (out.matched() < 1) return false;
    T sample;
    bool any = false;
    while (in.take(sample)) { out.write(sample); ++echoed; any = true; }
    return any;
  }
  hil::dds::Reader<T> in;
  hil::dds::Writer<T> out;
  int echoed = 0;
};
}  // namespace

int main(int argc, char** argv) {
  int count = 1;
  double timeout_s = 60.0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--count" && i + 1 < argc) count = std::atoi(argv[++i]);
    else if (a == "--timeout-s" && i + 1 < argc) timeout_s = std::atof(argv[++i]);
    else { std::cerr << "dds_echo_peer: unknown argument '" << a << "'\n"; return 2; }
  }
  try {
    hil::dds::Participant participant("dds_echo_peer");
    Echo<hil::msg::ModelInfo> e1(participant, "ModelInfo");
    Echo<hil::msg::SensorFrame> e2(participant, "SensorFrame");
    Echo<hil::msg::PlantTruth> e3(participant, "PlantTruth");
    Echo<hil::msg::StateEstimate> e4(participant, "StateEstimate");
    Echo<hil::msg::ActuatorCommand> e5(participant, "ActuatorCommand");
    Echo<hil::msg::ActuatorState> e6(participant, "ActuatorState");
    Echo<hil::msg::MpcDiagnostics> e7(participant, "MpcDiagnostics");
    Echo<hil::msg::HealthEvent> e8(participant, "HealthEvent");
    Echo<hil::msg::FaultCommand> e9(participant, "FaultCommand");
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      // Every echo pumps each round (no short circuit).
      const bool pumped[] = {e1.pump(), e2.pump(), e3.pump(), e4.pump(), e5.pump(),
                             e6.pump(), e7.pump(), e8.pump(), e9.pump()};
      const bool any = std::any_of(std::begin(pumped), std::end(pumped), [](bool b) { return b; });
      const bool done = e1.echoed >= count && e2.echoed >= count && e3.echoed >= count && e4.echoed >= count &&
                        e5.echoed >= count && e6.echoed >= count && e7.echoed >= count && e8.echoed >= count &&
                        e9.echoed >= count;
      if (done) {
        // Let the reliable writers deliver before the participant goes away.
        e1.out.wait_for_acknowledgments(std::chrono::seconds(5));
        e9.out.wait_for_acknowledgments(std::chrono::seconds(5));
        std::cout << "dds_echo_peer: echoed " << count << " sample(s) of each of 9 types\n";
        return 0;
      }
      if (std::chrono::steady_clock::now() > deadline) {
        std::cerr << "dds_echo_peer: timeout before all samples were echoed\n";
        return 1;
      }
      if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  } catch (const std::exception& e) {
    std::cerr << "dds_echo_peer: " << e.what() << "\n";
    return 1;
  }
}

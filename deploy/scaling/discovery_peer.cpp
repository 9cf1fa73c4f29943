// discovery_peer: one DDS participant with one writer and one reader on test/discovery (QoS profile test/echo)
// that measures how long discovery takes with many participants across hosts (docs/scaling.md, "Discovery and
// load"). It waits until its reader has matched --peers writers and its writer --peers readers (its own
// included: a participant's writer matches its own reader), prints one JSON line on stdout with the wall
// seconds from its participant's creation to each milestone, then stays until --linger-s has passed (so that the
// peers that start later find it) and exits 0; exit 1 when --timeout-s passes first (the counts it reached are
// printed). Run as many as a scenario needs: deploy/scenarios/discovery-12.toml.
//   build/bin/discovery_peer --peers 12 --name a1
#include <chrono>
#include <iostream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"

int main(int argc, char** argv) {
  CLI::App app{"discovery_peer: time to discover N participants on test/discovery (docs/scaling.md)"};
  int peers = 12;
  double linger_s = 10, timeout_s = 120;
  std::string name = "discovery_peer";
  app.add_option("--peers", peers, "participants with a test/discovery writer and reader, this one included")
      ->check(CLI::Range(1, 1000))->capture_default_str();
  app.add_option("--name", name, "this peer's name (in its JSON line)")->capture_default_str();
  app.add_option("--linger-s", linger_s, "wall seconds to stay after discovery")->capture_default_str();
  app.add_option("--timeout-s", timeout_s, "wall seconds to wait for the peers")->capture_default_str();
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  const auto t0 = std::chrono::steady_clock::now();
  auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  hil::dds::Participant p("discovery_peer");
  hil::dds::Writer<hil::msg::HealthEvent> w(p, "test/discovery");
  hil::dds::Reader<hil::msg::HealthEvent> r(p, "test/discovery");
  const double created_s = since();
  double readers_s = -1, writers_s = -1;
  while (since() < timeout_s && (readers_s < 0 || writers_s < 0)) {
    if (readers_s < 0 && w.matched() >= peers) readers_s = since();
    if (writers_s < 0 && r.matched() >= peers) writers_s = since();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const bool ok = readers_s >= 0 && writers_s >= 0;
  hil::Json j;
  j["name"] = name;
  j["peers"] = peers;
  j["entities_s"] = hil::json::rounded(created_s, 3);
  j["all_readers_s"] = hil::json::rounded(readers_s, 3);
  j["all_writers_s"] = hil::json::rounded(writers_s, 3);
  j["matched_readers"] = w.matched();
  j["matched_writers"] = r.matched();
  std::cout << hil::json::dump(j) << std::endl;
  while (ok && since() < std::max(linger_s, readers_s + 1.0)) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  return ok ? 0 : 1;
}

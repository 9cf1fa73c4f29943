// DDS Security with real processes (docs/security.md): the PKI is made by deploy/security/make-pki into
// a temporary directory; this test process holds the secure reader (participant "sec_actuator_reader", the
// role of actuator_gw) and sec_peer processes (tests/security/sec_peer.cpp) try to write mpc/command:
//   - an authorised writer (sec_mpc_writer, permissions of mpc) reaches the reader;
//   - a writer without security (no certificate) never does, though it runs on the same domain, and the
//     reader counts it as a failed authentication (Participant::rejected_participants);
//   - a writer with a valid certificate whose permissions do not allow mpc/command cannot create the
//     writer, and reports that on system/health (which it may publish);
//   - a writer whose certificate is from another CA is rejected in the handshake, which the reader counts.
// Each negative case runs next to an authorised control writer: "nothing arrived" is only asserted once
// the control's samples did arrive, so a slow discovery cannot make a negative case pass by accident.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>

#include "idl/dds.hpp"
#include "tests/support/child_process.hpp"

namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;
using hil::test::ChildProcess;

constexpr uint64_t kAuthorisedBase = 1000000;
constexpr uint64_t kUnsecuredBase = 2000000;
constexpr uint64_t kRogueBase = 3000000;
constexpr uint64_t kForeignBase = 4000000;
constexpr uint64_t kBaseSpan = 1000000;
constexpr auto kDiscoveryTimeout = 20s;             // only reached when a test fails
constexpr auto kQuietWindow = 3s;                   // after the control arrived: nothing else may

fs::path g_pki;          // the testbench PKI
fs::path g_foreign_pki;  // the same names, another CA

std::string make_pki(const fs::path& dir, const std::string& names) {
  const std::string cmd = hil::test::source_dir() + "/deploy/security/make-pki " + dir.string() + " " + names +
                          " > " + dir.string() + ".log 2>&1";
  return std::system(cmd.c_str()) == 0 ? std::string() : "make-pki failed: " + cmd;
}

class DdsSecurity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string tag = std::to_string(::getpid());
    g_pki = fs::temp_directory_path() / ("hil_sec_pki_" + tag);
    g_foreign_pki = fs::temp_directory_path() / ("hil_sec_foreign_pki_" + tag);
    fs::remove_all(g_pki);
    fs::remove_all(g_foreign_pki);
    setup_error_ = make_pki(g_pki, "sec_mpc_writer sec_actuator_reader sec_rogue_writer");
    if (setup_error_.empty()) setup_error_ = make_pki(g_foreign_pki, "sec_mpc_writer");
  }
  static void TearDownTestSuite() {
    fs::remove_all(g_pki);
    fs::remove_all(g_foreign_pki);
    fs::remove(g_pki.string() + ".log");
    fs::remove(g_foreign_pki.string() + ".log");
  }
  void SetUp() override { ASSERT_TRUE(setup_error_.empty()) << setup_error_; }

  hil::dds::ParticipantOptions secure_options() const {
    hil::dds::ParticipantOptions opt;
    opt.domain_id = hil::test::unique_domain_id();
    opt.security_dir = g_pki.string();
    return opt;
  }
  // A sec_peer writing mpc/command as `name` with the material of `pki` (empty: security off).
  std::unique_ptr<ChildProcess> peer(const std::string& name, const fs::path& pki, uint64_t seq_base,
                                     double duration_s) const {
    return std::make_unique<ChildProcess>(
        std::vector<std::string>{hil::test::bin_dir() + "/sec_peer", "--name", name, "--seq-base",
                                 std::to_string(seq_base), "--duration-s", std::to_string(duration_s)},
        std::map<std::string, std::string>{{"HIL_DOMAIN_ID", std::to_string(hil::test::unique_domain_id())},
                                           {"HIL_DDS_SECURITY_DIR", pki.string()}});
  }

  static std::string setup_error_;
};
std::string DdsSecurity::setup_error_;

// Reads mpc/command until a sample of the control writer arrived, then for kQuietWindow more; returns the
// set of seq ranges (base) seen.
std::set<uint64_t> bases_seen(hil::dds::Reader<hil::msg::ActuatorCommand>& reader) {
  std::set<uint64_t> bases;
  hil::msg::ActuatorCommand cmd;
  const auto give_up = std::chrono::steady_clock::now() + kDiscoveryTimeout;
  while (!bases.count(kAuthorisedBase) && std::chrono::steady_clock::now() < give_up) {
    if (reader.take(cmd, 100ms)) bases.insert(cmd.seq() / kBaseSpan * kBaseSpan);
  }
  const auto quiet_end = std::chrono::steady_clock::now() + kQuietWindow;
  while (std::chrono::steady_clock::now() < quiet_end) {
    if (reader.take(cmd, 100ms)) bases.insert(cmd.seq() / kBaseSpan * kBaseSpan);
  }
  return bases;
}

TEST_F(DdsSecurity, ParticipantWithoutMaterialIsAnErrorNamingTheFile) {
  auto opt = secure_options();
  try {
    hil::dds::Participant p("nobody", opt);
    FAIL() << "a participant without a certificate was created with security on";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find((g_pki / "nobody.cert.pem").string()), std::string::npos) << e.what();
  }
  opt.security_dir = (g_pki / "no-such-dir").string();
  try {
    hil::dds::Participant p("sec_actuator_reader", opt);
    FAIL() << "a missing security directory was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-dir"), std::string::npos) << e.what();
  }
}

TEST_F(DdsSecurity, PermissionsAllowOnlyTheOwnTopicsInProcess) {
  hil::dds::Participant rogue("sec_rogue_writer", secure_options());
  EXPECT_TRUE(rogue.secure());
  try {
    hil::dds::Writer<hil::msg::ActuatorCommand> w(rogue, hil::dds::topics::kCommand);
    FAIL() << "sec_rogue_writer could create a writer of mpc/command";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("may not publish 'mpc/command'"), std::string::npos) << e.what();
  }
  // Nor actuators/health, the cylinder events the mpc acts on: only actuator_gw may publish them.
  try {
    hil::dds::Writer<hil::msg::HealthEvent> w(rogue, hil::dds::topics::kActuatorHealth);
    FAIL() << "sec_rogue_writer could create a writer of actuators/health";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("may not publish 'actuators/health'"), std::string::npos) << e.what();
  }
  // What it is allowed: publish system/health, subscribe everything.
  EXPECT_NO_THROW(hil::dds::Writer<hil::msg::HealthEvent>(rogue, hil::dds::topics::kHealth));
  EXPECT_NO_THROW(hil::dds::Reader<hil::msg::ActuatorCommand>(rogue, hil::dds::topics::kCommand));
}

TEST_F(DdsSecurity, AuthorisedWriterReachesAuthorisedReader) {
  hil::dds::Participant participant("sec_actuator_reader", secure_options());
  hil::dds::Reader<hil::msg::ActuatorCommand> reader(participant, hil::dds::topics::kCommand);
  auto writer = peer("sec_mpc_writer", g_pki, kAuthorisedBase, 30);
  hil::msg::ActuatorCommand cmd;
  ASSERT_TRUE(reader.take(cmd, kDiscoveryTimeout)) << writer->output();
  EXPECT_EQ(cmd.seq() / kBaseSpan * kBaseSpan, kAuthorisedBase);
  ASSERT_EQ(cmd.force_N().size(), 2u);
  EXPECT_EQ(cmd.force_N()[0], 1.0);
  EXPECT_EQ(reader.matched(), 1);
  EXPECT_EQ(participant.rejected_participants(), 0);
}

TEST_F(DdsSecurity, WriterWithoutCertificateDoesNotReachSecureReader) {
  hil::dds::Participant participant("sec_actuator_reader", secure_options());
  hil::dds::Reader<hil::msg::ActuatorCommand> reader(participant, hil::dds::topics::kCommand);
  auto unsecured = peer("sec_mpc_writer", "", kUnsecuredBase, 4);
  auto control = peer("sec_mpc_writer", g_pki, kAuthorisedBase, 30);
  const auto bases = bases_seen(reader);
  EXPECT_TRUE(bases.count(kAuthorisedBase)) << control->output();
  EXPECT_FALSE(bases.count(kUnsecuredBase)) << "an unsecured writer reached the secure reader";
  EXPECT_EQ(unsecured->wait(10s), 0) << unsecured->output();
  EXPECT_NE(unsecured->output().find("security off"), std::string::npos) << unsecured->output();
  EXPECT_NE(unsecured->output().find("matched readers 0"), std::string::npos) << unsecured->output();
  EXPECT_GE(participant.rejected_participants(), 1) << "the unauthenticated participant was not reported";
}

TEST_F(DdsSecurity, WriterWithoutPermissionIsRefusedAndReported) {
  hil::dds::Participant participant("sec_actuator_reader", secure_options());
  hil::dds::Reader<hil::msg::ActuatorCommand> reader(participant, hil::dds::topics::kCommand);
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);
  auto rogue = peer("sec_rogue_writer", g_pki, kRogueBase, 5);
  auto control = peer("sec_mpc_writer", g_pki, kAuthorisedBase, 30);
  const auto bases = bases_seen(reader);
  EXPECT_TRUE(bases.count(kAuthorisedBase)) << control->output();
  EXPECT_FALSE(bases.count(kRogueBase)) << "a writer without the permission reached the reader";

  bool reported = false;
  hil::msg::HealthEvent event;
  const auto give_up = std::chrono::steady_clock::now() + kDiscoveryTimeout;
  while (!reported && std::chrono::steady_clock::now() < give_up) {
    if (health.take(event, 100ms) && event.source() == "sec_rogue_writer") {
      reported = true;
      EXPECT_EQ(event.code(), hil::dds::kHealthWriterDenied);
      EXPECT_EQ(event.severity(), hil::msg::SEVERITY_ERROR);
      EXPECT_NE(event.text().find("may not publish 'mpc/command'"), std::string::npos) << event.text();
    }
  }
  EXPECT_TRUE(reported) << "the refused writer's HealthEvent did not arrive\n" << rogue->output();
  EXPECT_EQ(rogue->wait(15s), 3) << rogue->output();
  EXPECT_NE(rogue->output().find("writer refused"), std::string::npos) << rogue->output();
}

TEST_F(DdsSecurity, CertificateOfAnotherCaIsRejectedInTheHandshake) {
  hil::dds::Participant participant("sec_actuator_reader", secure_options());
  hil::dds::Reader<hil::msg::ActuatorCommand> reader(participant, hil::dds::topics::kCommand);
  auto foreign = peer("sec_mpc_writer", g_foreign_pki, kForeignBase, 8);
  auto control = peer("sec_mpc_writer", g_pki, kAuthorisedBase, 30);
  const auto bases = bases_seen(reader);
  EXPECT_TRUE(bases.count(kAuthorisedBase)) << control->output();
  EXPECT_FALSE(bases.count(kForeignBase)) << "a writer certified by another CA reached the reader";
  EXPECT_TRUE(hil::dds::detail::wait_until([&] { return participant.rejected_participants() >= 1; }, 10s))
      << "the failed handshake was not reported\n" << foreign->output();
}

}  // namespace

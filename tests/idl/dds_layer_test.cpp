// The typed layer's own contract: QoS from the profiles file, clear errors for bad configuration.
#include <gtest/gtest.h>

#include <fstream>

#include "idl/dds.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;

TEST(DdsLayer, MissingProfilesFileIsAClearError) {
  hil::dds::ParticipantOptions opt;
  opt.profiles_file = "/nonexistent/profiles.xml";
  try {
    hil::dds::Participant p("x", opt);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/profiles.xml"), std::string::npos) << e.what();
  }
}

TEST(DdsLayer, TopicWithoutProfileIsRejected) {
  hil::dds::ParticipantOptions opt;
  opt.domain_id = hil::test::unique_domain_id();
  hil::dds::Participant p("layer_test", opt);
  try {
    hil::dds::Writer<hil::msg::HealthEvent> w(p, "no/such/topic");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/topic"), std::string::npos) << e.what();
  }
}

TEST(DdsLayer, BadDomainEnvironmentIsRejected) {
  ::setenv("HIL_DOMAIN_ID", "seven", 1);
  EXPECT_THROW(hil::dds::resolve_domain_id(-1), std::runtime_error);
  ::unsetenv("HIL_DOMAIN_ID");
  EXPECT_EQ(hil::dds::resolve_domain_id(-1), 0);
}

TEST(DdsLayer, TransientLocalModelInfoReachesALateReader) {
  hil::dds::ParticipantOptions opt;
  opt.domain_id = hil::test::unique_domain_id();
  hil::dds::Participant a("early", opt);
  hil::dds::Writer<hil::msg::ModelInfo> w(a, hil::dds::topics::kModelInfo);
  hil::msg::ModelInfo info;
  info.building_name("late-joiner");
  info.n_state(304);
  ASSERT_TRUE(w.write(info));
  hil::dds::Participant b("late", opt);
  hil::dds::Reader<hil::msg::ModelInfo> r(b, hil::dds::topics::kModelInfo);
  hil::msg::ModelInfo got;
  ASSERT_TRUE(r.take(got, 10s));
  EXPECT_EQ(got.building_name(), "late-joiner");
  EXPECT_EQ(got.n_state(), 304u);
}

// Reader::min_clock_delta_ns: reception - source stamp of the samples taken, the smallest. Both participants
// share this host's clock, so it is the transit alone: positive and well below a second; before any sample,
// none (0 would read as a clock offset).
TEST(DdsLayer, ReaderKeepsTheSmallestReceptionMinusSourceStamp) {
  hil::dds::ParticipantOptions opt;
  opt.domain_id = hil::test::unique_domain_id();
  hil::dds::Participant a("writer", opt), b("reader", opt);
  hil::dds::Writer<hil::msg::HealthEvent> w(a, hil::dds::topics::kHealth);
  hil::dds::Reader<hil::msg::HealthEvent> r(b, hil::dds::topics::kHealth);
  EXPECT_FALSE(r.min_clock_delta_ns().has_value());
  ASSERT_TRUE(w.wait_for_readers(1, 10s));
  hil::msg::HealthEvent e, got;
  std::optional<int64_t> first;
  for (uint32_t code = 1; code <= 3; ++code) {
    e.code(code);
    ASSERT_TRUE(w.write(e));
    ASSERT_TRUE(r.take(got, 10s));
    ASSERT_TRUE(r.min_clock_delta_ns().has_value());
    if (!first) first = r.min_clock_delta_ns();
    EXPECT_LE(*r.min_clock_delta_ns(), *first) << "a minimum never grows";
  }
  EXPECT_GE(*r.min_clock_delta_ns(), 0) << "one clock: reception after the source stamp";
  EXPECT_LT(*r.min_clock_delta_ns(), 1'000'000'000) << "a transit on one host, not seconds";
}

}  // namespace

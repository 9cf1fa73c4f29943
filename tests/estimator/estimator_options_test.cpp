// The estimator process's options (estimator/estimator_options.hpp): the defaults, the model options that
// reach EstimationModelOptions, the duration flag and its old name, and bad values rejected.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "estimator/estimator_options.hpp"
#include "tests/support/parse_options.hpp"

namespace {
using hil::estimator::EstimatorOptions;

EstimatorOptions parse(std::vector<std::string> args) {
  return hil::test::parse_options<EstimatorOptions>(hil::estimator::add_estimator_options, std::move(args));
}

TEST(EstimatorOptions, Defaults) {
  const EstimatorOptions o = parse({});
  EXPECT_TRUE(o.model.truncated_response);
  EXPECT_FALSE(o.model.static_correction);
  EXPECT_TRUE(o.model.first_frame_estimate);
  EXPECT_EQ(o.model.reduced_modes, 12);
  EXPECT_EQ(o.loop.max_duration_s, 0.0);
  EXPECT_EQ(o.mhe.window, 10);
  EXPECT_EQ(o.initial_prior, "flexibility");
  EXPECT_EQ(hil::estimator::parse_initial_prior(o.initial_prior),
            hil::estimator::EstimationModelOptions::InitialPrior::kFlexibility);
  EXPECT_THROW(hil::estimator::parse_initial_prior("none"), std::invalid_argument);
}

TEST(EstimatorOptions, ModelOptions) {
  const EstimatorOptions o = parse({"--static-correction", "on", "--truncated-response", "off", "--reduced-order",
                                    "8", "--process-noise", "10"});
  EXPECT_TRUE(o.model.static_correction);
  EXPECT_FALSE(o.model.truncated_response);
  EXPECT_EQ(o.model.reduced_modes, 8);
  EXPECT_EQ(o.model.process_noise_N2s, 10.0);
  EXPECT_FALSE(parse({"--static-correction", "false"}).model.static_correction);
  EXPECT_FALSE(parse({"--first-frame-estimate", "off"}).model.first_frame_estimate);
  EXPECT_THROW(parse({"--truncated-response", "maybe"}), CLI::ParseError);
}

TEST(EstimatorOptions, UnknownLoadOffByDefaultAndTheKindsDefaults) {
  using Kind = hil::estimator::EstimationModelOptions::UnknownLoad::Kind;
  EXPECT_EQ(parse({}).unknown_load.resolve().kind, Kind::kNone);
  const auto storeys = parse({"--unknown-load", "storeys", "--unknown-load-direction", "y"}).unknown_load.resolve();
  EXPECT_EQ(storeys.kind, Kind::kStoreys);
  EXPECT_EQ(storeys.direction, 1);
  EXPECT_EQ(storeys.rate_psd, hil::estimator::unknown_load_defaults(Kind::kStoreys).rate_psd);
  EXPECT_TRUE(storeys.truncated_static);
  const auto ground = parse({"--unknown-load", "ground", "--unknown-load-rate-psd", "50", "--unknown-load-time-constant-s",
                             "0.5", "--unknown-load-initial-std", "2", "--unknown-load-truncated-static", "off"})
                          .unknown_load.resolve();
  EXPECT_EQ(ground.kind, Kind::kGround);
  EXPECT_EQ(ground.rate_psd, 50.0);
  EXPECT_EQ(ground.time_constant_s, 0.5);
  EXPECT_EQ(ground.initial_std, 2.0);
  EXPECT_FALSE(ground.truncated_static);
  EXPECT_EQ(parse({"--unknown-load", "modes", "--unknown-load-count", "3"}).unknown_load.resolve().count, 3);
  EXPECT_THROW(parse({"--unknown-load", "wind"}), CLI::ParseError);
}

TEST(EstimatorOptions, DurationAndItsOldName) {
  EXPECT_EQ(parse({"--duration-s", "2.5"}).loop.max_duration_s, 2.5);
  EXPECT_EQ(parse({"--max-duration-s", "1.5"}).loop.max_duration_s, 1.5);
  EXPECT_THROW(parse({"--duration-s", "soon"}), CLI::ParseError);
}

TEST(EstimatorOptions, RejectsUnknownChoices) {
  EXPECT_THROW(parse({"--method", "ekf"}), CLI::ParseError);
  EXPECT_THROW(parse({"--robust-loss", "l1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--linear-solver", "cg"}), CLI::ParseError);
  EXPECT_THROW(parse({"--input-source", "wind"}), CLI::ParseError);
  EXPECT_THROW(parse({"--input-timing", "later"}), CLI::ParseError);
  EXPECT_EQ(parse({}).input_timing, "auto");
  EXPECT_EQ(parse({"--input-timing", "stamp"}).input_timing, "stamp");
  EXPECT_THROW(parse({"--initial-prior", "none"}), CLI::ParseError);
}

}  // namespace

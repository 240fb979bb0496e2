// The residual policy network: parity with the PyTorch twin (tools/t2a_reference_policy.py, data written by
// tools/make_policy_reference.py), an untrained policy returns exactly zero, and every load error names its cause.
#include "policy_test_util.hpp"

#include <track2act/policy/residual_policy.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

namespace {

using t2a::policy::ResidualPolicy;
using t2a_test::TinyPolicyConfig;

std::string policy_data(const std::string& name) { return std::string(T2A_TEST_DATA_DIR) + "/policy/" + name; }

std::vector<float> tensor(const t2a::io::SafeTensors& f, const std::string& name) { return f.to_float(name); }

double relative_error(const float* actual, const std::vector<float>& expected) {
  double diff = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    if (!std::isfinite(actual[i])) return INFINITY;
    diff = std::max(diff, std::abs(static_cast<double>(actual[i]) - expected[i]));
    scale = std::max(scale, std::abs(static_cast<double>(expected[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

void expect_parity(const std::string& what, const float* actual, const std::vector<float>& expected) {
  const double err = relative_error(actual, expected);
  std::printf("[parity] %-12s max rel err %.3e (%zu values)\n", what.c_str(), err, expected.size());
  EXPECT_LT(err, 1e-4) << what;
}

struct Inputs {
  std::vector<float> tracks, plan, z_cur, z_goal;
  float step = 3.f;
};

Inputs random_inputs(const ResidualPolicy& m, int p, std::uint32_t seed = 7) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Inputs in;
  in.tracks.resize(static_cast<std::size_t>(2 * m.horizon() * p));
  in.plan.resize(static_cast<std::size_t>(10 * m.plan_horizon()));
  in.z_cur.resize(512);
  in.z_goal.resize(512);
  for (auto* v : {&in.tracks, &in.plan, &in.z_cur, &in.z_goal}) {
    for (auto& x : *v) x = u(rng);
  }
  return in;
}

TEST(ResidualPolicy, MatchesThePyTorchReference) {
  const auto weights = t2a::io::SafeTensors::open(policy_data("policy_small.safetensors"));
  const auto ref = t2a::io::SafeTensors::open(policy_data("policy_small_ref.safetensors"));
  auto model = ResidualPolicy::load(weights, {});
  const auto tracks = tensor(ref, "tracks");
  const auto plan = tensor(ref, "plan");
  const auto step = tensor(ref, "step");
  const int P = static_cast<int>(ref.info("tracks").shape.at(1));
  ASSERT_EQ(ref.info("tracks").shape.at(0), 2 * model.horizon());
  ASSERT_EQ(ref.info("plan").shape.at(0), model.plan_horizon());
  std::vector<float> out(static_cast<std::size_t>(model.plan_horizon() * 7));
  t2a::policy::ResidualPolicyTrace trace;
  model.forward(tracks.data(), P, plan.data(), step.at(0), tensor(ref, "z_cur").data(), tensor(ref, "z_goal").data(),
                out.data(), &trace);
  expect_parity("cond", trace.condition.data(), tensor(ref, "cond"));
  expect_parity("tokens", trace.tokens.data(), tensor(ref, "tokens"));
  ASSERT_EQ(trace.blocks.size(), static_cast<std::size_t>(model.depth()));
  for (int i = 0; i < model.depth(); ++i) {
    expect_parity("block_" + std::to_string(i), trace.blocks[static_cast<std::size_t>(i)].data(),
                  tensor(ref, "block_" + std::to_string(i)));
  }
  expect_parity("out", out.data(), tensor(ref, "out"));
  // A second call (warm workspace) gives the same numbers.
  std::vector<float> again(out.size());
  model.forward(tracks.data(), P, plan.data(), step.at(0), tensor(ref, "z_cur").data(), tensor(ref, "z_goal").data(),
                again.data());
  EXPECT_EQ(again, out);
}

TEST(ResidualPolicy, ReadsItsShapeFromTheWeights) {
  TinyPolicyConfig c;
  c.hidden = 48, c.depth = 3, c.heads = 6, c.horizon = 5, c.plan_horizon = 3, c.mode = "actions";
  const auto m = ResidualPolicy::load(t2a_test::tiny_policy_file(c));
  EXPECT_EQ(m.hidden_size(), 48);
  EXPECT_EQ(m.depth(), 3);
  EXPECT_EQ(m.num_heads(), 6);
  EXPECT_EQ(m.horizon(), 5);
  EXPECT_EQ(m.plan_horizon(), 3);
  EXPECT_EQ(m.mode(), t2a::policy::ControlMode::kActions);
  EXPECT_FALSE(m.has_encoder());
}

TEST(ResidualPolicy, UntrainedPolicyReturnsExactlyZero) {
  TinyPolicyConfig c;
  c.zero_output = true;
  auto m = ResidualPolicy::load(t2a_test::tiny_policy_file(c));
  const auto in = random_inputs(m, 25);
  std::vector<float> out(static_cast<std::size_t>(m.plan_horizon() * 7), 1.f);
  m.forward(in.tracks.data(), 25, in.plan.data(), in.step, in.z_cur.data(), in.z_goal.data(), out.data());
  for (float v : out) EXPECT_EQ(v, 0.f);
}

TEST(ResidualPolicy, TrainedOutputDependsOnEveryInput) {
  auto m = ResidualPolicy::load(t2a_test::tiny_policy_file({}));
  const int P = 25;
  const auto in = random_inputs(m, P);
  const std::size_t n = static_cast<std::size_t>(m.plan_horizon() * 7);
  auto run = [&](const Inputs& x) {
    std::vector<float> out(n);
    m.forward(x.tracks.data(), P, x.plan.data(), x.step, x.z_cur.data(), x.z_goal.data(), out.data());
    for (float v : out) EXPECT_TRUE(std::isfinite(v));
    return out;
  };
  const auto base = run(in);
  Inputs a = in;
  a.tracks[3] += 0.5f;
  EXPECT_NE(run(a), base);
  a = in;
  a.plan[12] += 0.5f;
  EXPECT_NE(run(a), base);
  a = in;
  a.step = 4.f;
  EXPECT_NE(run(a), base);
  a = in;
  a.z_goal[100] += 1.f;
  EXPECT_NE(run(a), base);
  EXPECT_EQ(run(in), base);
}

TEST(ResidualPolicy, LoadErrorsNameTheTensor) {
  auto expect_error = [](const TinyPolicyConfig& c, const std::string& needle) {
    try {
      ResidualPolicy::load(t2a_test::tiny_policy_file(c));
      ADD_FAILURE() << "no error for " << needle;
    } catch (const t2a::Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  TinyPolicyConfig c;
  c.skip = {"final_layer.fc2.bias"};
  expect_error(c, "final_layer.fc2.bias");
  c = {};
  c.skip = {"plan_pos_embed"};
  expect_error(c, "plan_pos_embed");
  c = {};
  c.extra = {{"unexpected.weight", {3}}};
  expect_error(c, "unexpected.weight");
  c = {};
  c.mode = "imitation";
  expect_error(c, "imitation");
  c = {};
  c.heads = 5;  // 32 does not split into 5 heads
  expect_error(c, "heads");
  for (const char* bad : {"approach_along_y 0.06", "approach_along_z", "approach_along_z 6cm", "approach_along_x 2"}) {
    c = {};
    c.tool_frame = bad;
    expect_error(c, "tool_frame");
  }
  // Extra tensors may be allowed.
  c = {};
  c.extra = {{"unexpected.weight", {3}}};
  t2a::policy::ResidualPolicyOptions o;
  o.allow_extra_tensors = true;
  EXPECT_NO_THROW(ResidualPolicy::load(t2a_test::tiny_policy_file(c), o));
}

// The gripper a policy was trained on: the metadata's, the simulated gripper's where it names none.
TEST(ResidualPolicy, NamesTheToolFrameItWasTrainedOn) {
  TinyPolicyConfig c;
  const ResidualPolicy sim = ResidualPolicy::load(t2a_test::tiny_policy_file(c));
  EXPECT_TRUE(sim.tool_frame().tool_in_ee.isApprox(t2a::ToolFrame::approach_along_z(0.06).tool_in_ee, 0.0));
  c.tool_frame = "approach_along_x 0.15";
  const ResidualPolicy spot = ResidualPolicy::load(t2a_test::tiny_policy_file(c));
  EXPECT_TRUE(spot.tool_frame().approach_axis().isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(spot.tool_frame().point().isApprox(Eigen::Vector3d(0.15, 0, 0)));
}

// The camera its images came from in training: fixed where the metadata names none, "arm" for a hand camera.
TEST(ResidualPolicy, NamesTheCameraItWasTrainedOn) {
  TinyPolicyConfig c;
  EXPECT_FALSE(ResidualPolicy::load(t2a_test::tiny_policy_file(c)).trained_on_arm_camera());
  c.camera = "fixed";
  EXPECT_FALSE(ResidualPolicy::load(t2a_test::tiny_policy_file(c)).trained_on_arm_camera());
  c.camera = "arm";
  EXPECT_TRUE(ResidualPolicy::load(t2a_test::tiny_policy_file(c)).trained_on_arm_camera());
  c.camera = "wrist";
  try {
    ResidualPolicy::load(t2a_test::tiny_policy_file(c));
    ADD_FAILURE() << "no error for camera 'wrist'";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("metadata camera is 'wrist'"), std::string::npos) << e.what();
  }
}

TEST(ResidualPolicy, BadCallsAreErrors) {
  auto m = ResidualPolicy::load(t2a_test::tiny_policy_file({}));
  const auto in = random_inputs(m, 4);
  std::vector<float> out(static_cast<std::size_t>(m.plan_horizon() * 7));
  EXPECT_THROW(m.forward(in.tracks.data(), 0, in.plan.data(), 0.f, in.z_cur.data(), in.z_goal.data(), out.data()),
               t2a::InvalidArgument);
  EXPECT_THROW(m.forward(in.tracks.data(), 4, in.plan.data(), NAN, in.z_cur.data(), in.z_goal.data(), out.data()),
               t2a::InvalidArgument);
  std::vector<float> image(3 * 128 * 128);
  std::vector<float> z(512);
  EXPECT_THROW(m.encode(image.data(), z.data()), t2a::NotFoundError);
}

}  // namespace

namespace {

TEST(ResidualPolicy, ANarrowEncoderSetsTheEmbeddingSize) {
  TinyPolicyConfig c;
  c.with_encoder = true;
  c.encoder_width = 16;
  auto m = ResidualPolicy::load(t2a_test::tiny_policy_file(c));
  ASSERT_TRUE(m.has_encoder());
  EXPECT_EQ(m.embedding_size(), 128);
  std::vector<float> image(3 * 128 * 128, 100.f), z(128, NAN);
  m.encode(image.data(), z.data());
  for (float v : z) EXPECT_TRUE(std::isfinite(v));
}

TEST(ResidualPolicy, ShippedUntrainedWeightsLoadAndReturnZero) {
  auto m = ResidualPolicy::load(std::string(T2A_TEST_DATA_DIR) + "/models/policy_untrained.safetensors");
  EXPECT_EQ(m.embedding_size(), 128);
  EXPECT_EQ(m.plan_horizon(), 4);
  const auto in = random_inputs(m, 30);
  std::vector<float> zc(128, 0.5f), zg(128, -0.5f), out(static_cast<std::size_t>(m.plan_horizon() * 7), 1.f);
  m.forward(in.tracks.data(), 30, in.plan.data(), 2.f, zc.data(), zg.data(), out.data());
  for (float v : out) EXPECT_EQ(v, 0.f);
}

}  // namespace

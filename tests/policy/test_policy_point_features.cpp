// The residual policy's point features (metadata point_features): parity with the PyTorch twin
// (tests/data/policy/policy_point_features_ref.safetensors, written by tools/make_policy_reference.py), a zero
// projection leaves the policy it extends unchanged, and bad weights or calls are refused by name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/pipeline/policy_corrector.hpp>
#include <track2act/policy/residual_policy.hpp>
#include "../nn/nn_test_util.hpp"

namespace {

using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;
using t2a::policy::ResidualPolicy;

const SafeTensors& reference() {
  static const SafeTensors ref =
      SafeTensors::open(std::string(T2A_TEST_DATA_DIR) + "/policy/policy_point_features_ref.safetensors");
  return ref;
}

// The reference policy's generated weights and metadata; `changes` replace metadata entries ("" removes one),
// `skip` leaves tensors out.
SafeTensors reference_policy(const std::map<std::string, std::string>& changes = {},
                             const std::vector<std::string>& skip = {}) {
  SafeTensorsWriter all;
  t2a_test::add_generated_weights(reference(), all);
  const SafeTensors generated = t2a_test::to_file(all, "generated");
  SafeTensorsWriter w;
  for (const std::string& name : generated.names()) {
    if (std::find(skip.begin(), skip.end(), name) != skip.end()) continue;
    const auto v = generated.to_float(name);
    w.add_f32(name, generated.info(name).shape, v.data());
  }
  t2a_test::add_model_metadata(reference(), w, changes);
  return SafeTensors::from_bytes(w.serialize(), "policy_point_features");
}

std::vector<float> planar(const std::string& name) {
  const auto v = reference().to_float(name);  // (128, 128, 3)
  std::vector<float> out(v.size());
  for (std::size_t p = 0; p < 128 * 128; ++p) {
    for (std::size_t c = 0; c < 3; ++c) out[c * 128 * 128 + p] = v[p * 3 + c];
  }
  return out;
}

TEST(PolicyPointFeatures, MatchThePyTorchReference) {
  const auto& ref = reference();
  t2a::policy::ResidualPolicyOptions o;
  o.num_threads = 1;
  auto m = ResidualPolicy::load(reference_policy(), o);
  ASSERT_TRUE(m.has_point_features());
  EXPECT_EQ(m.point_feature_stages(), (std::vector<int>{1, 2}));
  const auto current = planar("current_image"), goal = planar("goal_image");
  std::vector<float> z_cur(static_cast<std::size_t>(m.embedding_size())), z_goal(z_cur.size());
  t2a::nn::StageMaps maps_cur, maps_goal;
  m.encode(current.data(), z_cur.data(), &maps_cur);
  m.encode(goal.data(), z_goal.data(), &maps_goal);
  t2a_test::expect_parity("policy_pf.z_cur", z_cur.data(), ref.to_float("z_cur"));
  t2a_test::expect_parity("policy_pf.z_goal", z_goal.data(), ref.to_float("z_goal"));

  const auto tracks = ref.to_float("tracks");
  const auto plan = ref.to_float("plan");
  const float step = ref.to_float("step").at(0);
  const int p = static_cast<int>(ref.info("tracks").shape.at(1));
  std::vector<float> out(static_cast<std::size_t>(m.plan_horizon() * 7));
  t2a::policy::ResidualPolicyTrace trace;
  m.forward(tracks.data(), p, plan.data(), step, z_cur.data(), z_goal.data(), out.data(), &trace,
            {&maps_cur, &maps_goal});
  t2a_test::expect_parity("policy_pf.point_inputs", trace.point_inputs.data(), ref.to_float("point_inputs"));
  t2a_test::expect_parity("policy_pf.cond", trace.condition.data(), ref.to_float("cond"));
  t2a_test::expect_parity("policy_pf.tokens", trace.tokens.data(), ref.to_float("tokens"));
  ASSERT_EQ(trace.blocks.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    t2a_test::expect_parity("policy_pf.block_" + std::to_string(i), trace.blocks[static_cast<std::size_t>(i)].data(),
                            ref.to_float("block_" + std::to_string(i)));
  }
  t2a_test::expect_parity("policy_pf.out", out.data(), ref.to_float("out"));

  // The goal's maps reach the output: the current image's maps in their place change it.
  std::vector<float> swapped(out.size());
  m.forward(tracks.data(), p, plan.data(), step, z_cur.data(), z_goal.data(), swapped.data(), nullptr,
            {&maps_cur, &maps_cur});
  EXPECT_NE(swapped, out);
}

t2a::io::Image image(const std::string& name) {
  const auto v = reference().to_float(name);
  t2a::io::Image im(128, 128, 3);
  for (std::size_t i = 0; i < v.size(); ++i) im.pixels[i] = static_cast<std::uint8_t>(v[i]);
  return im;
}

// The executor's corrector encodes both images with their maps and gives the reference's actions: the images are
// already 128 x 128 and the tracks in their pixels, so nothing is resized.
TEST(PolicyPointFeatures, TheCorrectorPassesBothImagesMaps) {
  const auto& ref = reference();
  auto m = ResidualPolicy::load(reference_policy());
  const auto normalised = ref.to_float("tracks");  // (2H, P), normalised over 0..96 px
  const int horizon = m.horizon();
  const int p = static_cast<int>(ref.info("tracks").shape.at(1));
  t2a::Tracks tracks(p, horizon, {128, 128});
  for (int i = 0; i < p; ++i) {
    for (int t = 0; t < horizon; ++t) {
      const auto at = [&](int k) { return normalised[static_cast<std::size_t>((2 * t + k) * p + i)]; };
      tracks.set_point(i, t, Eigen::Vector2f((at(0) + 1.f) * 48.f, (at(1) + 1.f) * 48.f));
    }
  }
  const auto tokens = ref.to_float("plan");  // (h, 10): translation, the rotation's first two columns, gripper
  std::vector<t2a::policy::PlanStep> window(static_cast<std::size_t>(m.plan_horizon()));
  for (std::size_t k = 0; k < window.size(); ++k) {
    const float* tok = tokens.data() + k * 10;
    const Eigen::Vector3d c0(tok[3], tok[4], tok[5]), c1(tok[6], tok[7], tok[8]);
    Eigen::Matrix3d r;
    r << c0, c1, c0.cross(c1);
    window[k].ee_in_base.linear() = r;
    window[k].ee_in_base.translation() = Eigen::Vector3d(tok[0], tok[1], tok[2]);
    window[k].gripper_opening = tok[9];
  }
  t2a::pipeline::PolicyCorrector corrector(m, image("goal_image"), tracks);
  t2a::robot::Observation now;
  now.rgb = image("current_image");
  const auto actions = corrector.predict(now, static_cast<int>(ref.to_float("step").at(0)), window);
  const auto expected = ref.to_float("out");  // (h, 7)
  ASSERT_EQ(actions.size(), window.size());
  std::vector<float> got;
  for (const auto& a : actions) {
    for (int i = 0; i < 3; ++i) got.push_back(static_cast<float>(a.translation[i]));
    for (int i = 0; i < 3; ++i) got.push_back(static_cast<float>(a.rotation[i]));
    got.push_back(static_cast<float>(a.gripper));
  }
  t2a_test::expect_parity("policy_pf.corrector", got.data(), expected);
}

// With point_embedder zero, a policy extended from one without point features gives that policy's numbers: what
// tools/train_residual.py --point-features --init starts from.
TEST(PolicyPointFeatures, AZeroProjectionLeavesThePolicyUnchanged) {
  SafeTensorsWriter w;
  const SafeTensors with = reference_policy();
  for (const std::string& name : with.names()) {
    auto v = with.to_float(name);
    if (name.rfind("point_embedder.", 0) == 0) std::fill(v.begin(), v.end(), 0.f);
    w.add_f32(name, with.info(name).shape, v.data());
  }
  t2a_test::add_model_metadata(reference(), w);
  auto extended = ResidualPolicy::load(SafeTensors::from_bytes(w.serialize(), "zero"));
  auto plain = ResidualPolicy::load(
      reference_policy({{"point_features", ""}}, {"point_embedder.weight", "point_embedder.bias"}));
  ASSERT_FALSE(plain.has_point_features());
  const auto current = planar("current_image"), goal = planar("goal_image");
  std::vector<float> zc(static_cast<std::size_t>(plain.embedding_size())), zg(zc.size());
  t2a::nn::StageMaps mc, mg;
  extended.encode(current.data(), zc.data(), &mc);
  extended.encode(goal.data(), zg.data(), &mg);
  const auto tracks = reference().to_float("tracks");
  const auto plan = reference().to_float("plan");
  const int p = static_cast<int>(reference().info("tracks").shape.at(1));
  std::vector<float> a(static_cast<std::size_t>(plain.plan_horizon() * 7)), b(a.size());
  extended.forward(tracks.data(), p, plan.data(), 5.f, zc.data(), zg.data(), a.data(), nullptr, {&mc, &mg});
  plain.forward(tracks.data(), p, plan.data(), 5.f, zc.data(), zg.data(), b.data());
  EXPECT_EQ(a, b);
}

template <typename E>
void expect_load_error(const std::map<std::string, std::string>& changes, const std::vector<std::string>& skip,
                       const std::string& needle) {
  try {
    ResidualPolicy::load(reference_policy(changes, skip));
    ADD_FAILURE() << "no error for " << needle;
  } catch (const E& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(PolicyPointFeatures, BadWeightsAreRefusedByName) {
  expect_load_error<t2a::FormatError>({{"point_features", "layer2,layer5"}}, {}, "layer5");
  expect_load_error<t2a::FormatError>({{"point_features", "layer2,layer2"}}, {}, "twice");
  // A projection that no metadata explains, and metadata whose stages disagree with the projection's width.
  expect_load_error<t2a::FormatError>({{"point_features", ""}}, {}, "point_embedder.weight");
  expect_load_error<t2a::ShapeError>({{"point_features", "layer2"}}, {}, "point_embedder.weight");
  expect_load_error<t2a::Error>({}, {"point_embedder.bias"}, "point_embedder.bias");
}

TEST(PolicyPointFeatures, ForwardWithoutTheMapsIsAnError) {
  auto m = ResidualPolicy::load(reference_policy());
  const auto tracks = reference().to_float("tracks");
  const auto plan = reference().to_float("plan");
  const int p = static_cast<int>(reference().info("tracks").shape.at(1));
  std::vector<float> z(static_cast<std::size_t>(m.embedding_size()), 0.1f);
  std::vector<float> out(static_cast<std::size_t>(m.plan_horizon() * 7));
  EXPECT_THROW(m.forward(tracks.data(), p, plan.data(), 1.f, z.data(), z.data(), out.data()), t2a::InvalidArgument);
  t2a::nn::StageMaps empty;
  EXPECT_THROW(m.forward(tracks.data(), p, plan.data(), 1.f, z.data(), z.data(), out.data(), nullptr, {&empty, &empty}),
               t2a::InvalidArgument);
}

}  // namespace

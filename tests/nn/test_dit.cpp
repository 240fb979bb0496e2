// DiT parity with the PyTorch reference (tools/make_reference.py): every intermediate and the output within 1e-4,
// for the small configuration (both variants) and one block at the released width; loading errors name the tensor.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <track2act/nn/dit.hpp>
#include "nn_test_util.hpp"

namespace {

using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;
using t2a::nn::DiT;
using t2a::nn::DiTOptions;
using t2a::nn::DiTTrace;
using t2a_test::expect_parity;
using t2a_test::nn_data;

// Copies every tensor of `file` (except `drop`) into a writer.
SafeTensorsWriter copy_of(const SafeTensors& file, const std::string& drop = "") {
  SafeTensorsWriter w;
  for (const auto& t : file.tensors()) {
    if (t.name == drop) continue;
    const auto v = file.to_float(t.name);
    w.add_f32(t.name, t.shape, v.data());
  }
  for (const auto& [k, v] : file.metadata()) w.set_metadata(k, v);
  return w;
}

void check_samples(DiT& model, const SafeTensors& ref, const std::string& prefix) {
  const int c = model.in_channels();
  const auto x = ref.to_float("x");
  const auto t = ref.to_float("t");
  const auto z = ref.to_float("z");
  const int p = static_cast<int>(ref.info("x").shape[2]);
  for (int s = 0; s < 2; ++s) {
    const std::string sp = prefix + "s" + std::to_string(s) + ".";
    std::vector<float> y(static_cast<std::size_t>(model.hidden_size()));
    std::vector<float> cond(y.size());
    model.embed_label(z.data() + s * 1024, y.data());
    model.condition(t[static_cast<std::size_t>(s)], y.data(), cond.data());
    expect_parity(sp + "condition", cond.data(), ref.to_float(sp + "condition"));
    std::vector<float> out(static_cast<std::size_t>(model.out_channels() * p));
    DiTTrace trace;
    model.forward(x.data() + static_cast<std::size_t>(s) * c * p, p, cond.data(), out.data(), &trace);
    expect_parity(sp + "x_embed", trace.x_embed.data(), ref.to_float(sp + "x_embed"));
    ASSERT_EQ(trace.blocks.size(), static_cast<std::size_t>(model.depth()));
    for (int i = 0; i < model.depth(); ++i) {
      const std::string name = sp + "block" + std::to_string(i);
      expect_parity(name, trace.blocks[static_cast<std::size_t>(i)].data(), ref.to_float(name));
    }
    expect_parity(sp + "out", out.data(), ref.to_float(sp + "out"));
    // The convenience overload (condition inside) gives the same output.
    std::vector<float> out2(out.size());
    model.forward(x.data() + static_cast<std::size_t>(s) * c * p, p, t[static_cast<std::size_t>(s)], y.data(),
                  out2.data());
    EXPECT_EQ(out, out2);
  }
}

TEST(DiT, SmallConfigurationMatchesPyTorchInEveryIntermediate) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  const auto ref = SafeTensors::open(nn_data("dit_small_ref.safetensors"));
  DiTOptions opt;
  opt.num_threads = 2;
  DiT model = DiT::load(weights, opt);
  EXPECT_EQ(model.depth(), 2);
  EXPECT_EQ(model.hidden_size(), 64);
  EXPECT_EQ(model.num_heads(), 4);  // from the metadata
  EXPECT_EQ(model.horizon(), 8);
  EXPECT_TRUE(model.learn_sigma());
  EXPECT_FALSE(model.has_pos_embed());
  check_samples(model, ref, "");
}

TEST(DiT, SmallConfigurationSingleThreadedGivesTheSameNumbers) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  const auto ref = SafeTensors::open(nn_data("dit_small_ref.safetensors"));
  DiTOptions opt;
  opt.num_threads = 1;
  DiT model = DiT::load(weights, opt);
  check_samples(model, ref, "");
}

// Prepared timesteps (one adaLN product per layer for a sampler's steps) give the outputs of unprepared forwards
// bit for bit, at every precision this processor runs; the prepared conditions are found, others computed.
TEST(DiT, PreparedTimestepsGiveTheSameOutputsBitForBit) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  const auto ref = SafeTensors::open(nn_data("dit_small_ref.safetensors"));
  std::vector<t2a::nn::Precision> precisions{t2a::nn::Precision::fp32};
  if (t2a::nn::cpu_supports_bf16()) precisions.push_back(t2a::nn::Precision::bf16);
  for (const auto precision : precisions) {
    DiTOptions opt;
    opt.num_threads = 2;
    opt.precision = precision;
    DiT model = DiT::load(weights, opt);
    const int p = static_cast<int>(ref.info("x").shape[2]);
    const auto x = ref.to_float("x");
    const auto z = ref.to_float("z");
    std::vector<float> y(static_cast<std::size_t>(model.hidden_size()));
    model.embed_label(z.data(), y.data());
    const std::vector<float> prepared_steps{999.f, 500.f, 3.f};
    const std::vector<float> all_steps{999.f, 500.f, 3.f, 250.f};  // the last one is not prepared
    std::vector<std::vector<float>> expected;
    for (const float t : all_steps) {
      expected.emplace_back(static_cast<std::size_t>(model.out_channels() * p));
      model.forward(x.data(), p, t, y.data(), expected.back().data());
    }
    model.prepare_timesteps(prepared_steps.data(), 3, y.data());
    ASSERT_EQ(model.num_prepared_timesteps(), 3);
    std::vector<float> cond(y.size()), out(expected[0].size());
    for (std::size_t i = 0; i < all_steps.size(); ++i) {
      model.condition(all_steps[i], y.data(), cond.data());
      EXPECT_EQ(model.prepared_index(cond.data()), i < 3 ? static_cast<int>(i) : -1) << all_steps[i];
      model.forward(x.data(), p, all_steps[i], y.data(), out.data());
      EXPECT_EQ(out, expected[i]) << "t " << all_steps[i] << " at " << t2a::nn::to_string(precision);
    }
    model.prepare_timesteps(nullptr, 0, nullptr);
    EXPECT_EQ(model.num_prepared_timesteps(), 0);
    model.condition(999.f, y.data(), cond.data());
    EXPECT_EQ(model.prepared_index(cond.data()), -1);
  }
}

TEST(DiT, PositionEmbeddingVariantMatchesPyTorch) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  const auto ref = SafeTensors::open(nn_data("dit_small_ref.safetensors"));
  auto w = copy_of(weights);
  const auto pos = ref.to_float("pos_embed");
  w.add_f32("pos_embed", ref.info("pos_embed").shape, pos.data());
  const auto file = t2a_test::to_file(w, "dit_small+pos_embed");
  DiT model = DiT::load(file);
  ASSERT_TRUE(model.has_pos_embed());
  EXPECT_EQ(model.pos_embed_points(), 25);
  check_samples(model, ref, "pos.");
  // A different point count than the table was made for is refused.
  std::vector<float> x(16 * 24), c(64), out(32 * 24);
  EXPECT_THROW(model.forward(x.data(), 24, c.data(), out.data()), t2a::ShapeError);
}

TEST(DiT, ReleasedWidthBlockAndConditionMatchPyTorch) {
  const auto ref = SafeTensors::open(nn_data("dit_wide_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  w.set_metadata("num_heads", ref.metadata_or("num_heads", ""));
  const auto file = t2a_test::to_file(w, "dit_wide(generated)");
  DiT model = DiT::load(file);
  ASSERT_EQ(model.hidden_size(), 1024);
  ASSERT_EQ(model.num_heads(), 16);
  ASSERT_EQ(model.depth(), 1);
  const auto z = ref.to_float("z");
  const float t = ref.to_float("t")[0];
  std::vector<float> y(1024), cond(1024);
  model.embed_label(z.data(), y.data());
  model.condition(t, y.data(), cond.data());
  expect_parity("wide.condition", cond.data(), ref.to_float("condition"));
  const auto x = ref.to_float("x");
  std::vector<float> out(static_cast<std::size_t>(model.out_channels()) * 400);
  DiTTrace trace;
  model.forward(x.data(), 400, cond.data(), out.data(), &trace);
  expect_parity("wide.block0", trace.blocks.at(0).data(), ref.to_float("block0"));
  expect_parity("wide.out", out.data(), ref.to_float("out"));
}

TEST(DiT, TimestepEmbeddingIsCosinesFirstInFloat32) {
  float e[256];
  t2a::nn::timestep_frequency_embedding(0.f, 256, e);
  for (int i = 0; i < 128; ++i) {
    EXPECT_EQ(e[i], 1.f);
    EXPECT_EQ(e[128 + i], 0.f);
  }
  t2a::nn::timestep_frequency_embedding(999.f, 256, e);
  EXPECT_FLOAT_EQ(e[0], std::cos(999.f));
  EXPECT_FLOAT_EQ(e[128], std::sin(999.f));
}

// --- loading errors ----------------------------------------------------------------------------------------------

std::string load_error(const SafeTensors& file, const DiTOptions& opt = {}) {
  try {
    DiT::load(file, opt);
  } catch (const t2a::Error& e) {
    return e.what();
  }
  return "";
}

TEST(DiTLoading, MissingTensorIsNamed) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  const auto file = t2a_test::to_file(copy_of(weights, "blocks.1.mlp.fc2.bias"), "no-fc2-bias");
  EXPECT_THROW(DiT::load(file), t2a::NotFoundError);
  EXPECT_NE(load_error(file).find("blocks.1.mlp.fc2.bias"), std::string::npos) << load_error(file);
}

TEST(DiTLoading, WrongShapeIsNamed) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  auto w = copy_of(weights, "blocks.0.attn.proj.weight");
  std::vector<float> bad(64 * 63, 0.5f);
  w.add_f32("blocks.0.attn.proj.weight", {64, 63}, bad.data());
  const auto file = t2a_test::to_file(w, "bad-proj");
  EXPECT_THROW(DiT::load(file), t2a::ShapeError);
  EXPECT_NE(load_error(file).find("blocks.0.attn.proj.weight"), std::string::npos) << load_error(file);
}

TEST(DiTLoading, UnexpectedTensorIsNamedUnlessAllowed) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  auto w = copy_of(weights);
  const float one = 1.f;
  w.add_f32("blocks.0.attn.extra_scale", {1}, &one);
  const auto file = t2a_test::to_file(w, "extra");
  EXPECT_THROW(DiT::load(file), t2a::FormatError);
  EXPECT_NE(load_error(file).find("blocks.0.attn.extra_scale"), std::string::npos) << load_error(file);
  DiTOptions opt;
  opt.allow_extra_tensors = true;
  EXPECT_NO_THROW(DiT::load(file, opt));
}

TEST(DiTLoading, HeadCountComesFromMetadataOrOption) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  auto w = copy_of(weights);
  w.set_metadata("num_heads", "");
  const auto file = t2a_test::to_file(w, "no-heads");
  EXPECT_THROW(DiT::load(file), t2a::InvalidArgument);
  DiTOptions opt;
  opt.num_heads = 4;
  EXPECT_EQ(DiT::load(file, opt).num_heads(), 4);
  opt.num_heads = 5;  // 64 does not split into 5 heads
  EXPECT_THROW(DiT::load(file, opt), t2a::InvalidArgument);
  auto w2 = copy_of(weights);
  w2.set_metadata("num_heads", "four");
  EXPECT_THROW(DiT::load(t2a_test::to_file(w2, "bad-heads")), t2a::FormatError);
}

TEST(DiTLoading, DepthFollowsTheWeights) {
  const auto weights = SafeTensors::open(nn_data("dit_small.safetensors"));
  SafeTensorsWriter w;
  for (const auto& t : weights.tensors()) {
    if (t.name.rfind("blocks.1.", 0) == 0) continue;
    const auto v = weights.to_float(t.name);
    w.add_f32(t.name, t.shape, v.data());
  }
  w.set_metadata("num_heads", "4");
  EXPECT_EQ(DiT::load(t2a_test::to_file(w, "one-block")).depth(), 1);
}

}  // namespace

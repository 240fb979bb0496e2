// The small models' extensions against the PyTorch twin (tools/make_point_feature_reference.py): point features
// (metadata point_features, nn/point_features.hpp; tests/data/nn/point_features_ref.safetensors) and point features
// with image tokens in context (metadata context_tokens; context_tokens_ref.safetensors): the encoder maps sampled
// at the queries, the token offsets, the image tokens, every DiT intermediate and a whole DDIM prediction; point
// features with correlation (metadata correlation; correlation_ref.safetensors): the distributions over the goal
// maps' cells too; and bad weights refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/point_features.hpp>
#include <track2act/nn/track_network.hpp>
#include <track2act/predict/track_predictor.hpp>
#include "predict_test_util.hpp"

namespace {

using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;

const char* const kPointFeatures = "point_features_ref.safetensors";
const char* const kContextTokens = "context_tokens_ref.safetensors";
const char* const kCorrelation = "correlation_ref.safetensors";

const SafeTensors& reference(const std::string& name = kPointFeatures) {
  static std::map<std::string, SafeTensors> refs;
  auto it = refs.find(name);
  if (it == refs.end()) it = refs.emplace(name, SafeTensors::open(t2a_test::nn_data(name))).first;
  return it->second;
}

// A reference model's weights (generated) and metadata, with metadata entries replaced or (value "") removed.
SafeTensorsWriter model_writer(const std::map<std::string, std::string>& changes = {},
                               const std::string& name = kPointFeatures) {
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(reference(name), w);
  t2a_test::add_model_metadata(reference(name), w, changes);
  return w;
}

std::string model_path(const std::string& name = kPointFeatures) {
  const std::string p = t2a_test::temp_dir() + "/model_" + name;
  model_writer({}, name).write(p);
  return p;
}

std::vector<float> planar(const std::string& name) {
  const auto v = reference().to_float(name);  // (128, 128, 3), the same images in both files
  std::vector<float> out(v.size());
  for (std::size_t p = 0; p < 128 * 128; ++p) {
    for (std::size_t c = 0; c < 3; ++c) out[c * 128 * 128 + p] = v[p * 3 + c];
  }
  return out;
}

t2a::io::Image image(const std::string& name) {
  const auto v = reference().to_float(name);
  t2a::io::Image im(128, 128, 3);
  for (std::size_t i = 0; i < v.size(); ++i) im.pixels[i] = static_cast<std::uint8_t>(v[i]);
  return im;
}

void expect_intermediates_match(const std::string& name) {
  const auto& ref = reference(name);
  const std::string tag = name.substr(0, name.find("_ref"));
  const auto file = SafeTensors::open(model_path(name));
  t2a::nn::DiTOptions o;
  o.num_threads = 1;
  auto net = t2a::nn::TrackNetwork::load(file, o);
  ASSERT_TRUE(net.has_point_features());
  ASSERT_EQ(net.has_context_tokens(), ref.contains("context"));
  ASSERT_EQ(net.has_correlation(), ref.contains("correlation_inputs"));
  ASSERT_EQ(net.point_feature_stages(), (std::vector<int>{1, 2, 3}));
  const auto a = planar("initial_image"), b = planar("goal_image");
  const int d = net.dit().hidden_size();
  std::vector<float> y(static_cast<std::size_t>(d));
  net.encode(a.data(), b.data(), 128, 128, y.data());
  t2a_test::expect_parity(tag + ".y", y.data(), ref.to_float("y"));

  const auto query = ref.to_float("query");
  const int p = static_cast<int>(query.size() / 2);
  const auto expected_inputs = ref.to_float("point_inputs");
  std::vector<float> inputs(expected_inputs.size());
  net.point_inputs_rows(query.data(), p, inputs.data());
  t2a_test::expect_parity(tag + ".inputs", inputs.data(), expected_inputs);
  if (net.has_correlation()) {
    ASSERT_EQ(net.correlation_stages(), (std::vector<int>{1, 2}));
    const auto expected = ref.to_float("correlation_inputs");
    ASSERT_EQ(expected.size(), static_cast<std::size_t>(p) * (256 + 64));  // 16 x 16 + 8 x 8 goal cells
    std::vector<float> distributions(expected.size());
    net.correlation_inputs_rows(query.data(), p, distributions.data());
    t2a_test::expect_parity(tag + ".correlation", distributions.data(), expected);
    for (int i = 0; i < p; ++i) {  // each stage's part is a distribution times its cells: mean 1
      double first = 0, second = 0;
      for (int j = 0; j < 256; ++j) first += distributions[static_cast<std::size_t>(i * 320 + j)];
      for (int j = 256; j < 320; ++j) second += distributions[static_cast<std::size_t>(i * 320 + j)];
      EXPECT_NEAR(first / 256, 1.0, 1e-5);
      EXPECT_NEAR(second / 64, 1.0, 1e-5);
    }
  }
  std::vector<float> offsets(static_cast<std::size_t>(p) * static_cast<std::size_t>(d));
  net.embed_points(query.data(), p, offsets.data());
  t2a_test::expect_parity(tag + ".offsets", offsets.data(), ref.to_float("point_offsets"));

  t2a::nn::TokenInputs extra;
  extra.point_offsets = offsets.data();
  std::vector<float> context;
  if (net.has_context_tokens()) {
    ASSERT_EQ(net.context_token_count(), 128);  // 8 x 8 layer3 cells of each image
    context.resize(static_cast<std::size_t>(net.context_token_count()) * static_cast<std::size_t>(d));
    net.embed_context(context.data());
    t2a_test::expect_parity(tag + ".context", context.data(), ref.to_float("context"));
    extra.context = context.data();
    extra.context_tokens = net.context_token_count();
  }

  std::vector<float> c(static_cast<std::size_t>(d));
  net.dit().condition(ref.to_float("t")[0], y.data(), c.data());
  std::vector<float> out(static_cast<std::size_t>(net.dit().out_channels()) * static_cast<std::size_t>(p));
  t2a::nn::DiTTrace trace;
  const auto x = ref.to_float("x");
  net.dit().forward(x.data(), p, c.data(), out.data(), &trace, extra);
  t2a_test::expect_parity(tag + ".x_embed", trace.x_embed.data(), ref.to_float("x_embed"));
  for (int i = 0; i < net.dit().depth(); ++i) {
    t2a_test::expect_parity(tag + ".block" + std::to_string(i), trace.blocks[static_cast<std::size_t>(i)].data(),
                            ref.to_float("block" + std::to_string(i)));
  }
  t2a_test::expect_parity(tag + ".out", out.data(), ref.to_float("out"));

  // Without the offsets (or the image tokens) the output differs: the extensions reach the point tokens.
  std::vector<float> plain(out.size());
  t2a::nn::TokenInputs without_offsets = extra;
  without_offsets.point_offsets = nullptr;
  net.dit().forward(x.data(), p, c.data(), plain.data(), nullptr, without_offsets);
  EXPECT_GT(t2a_test::relative_error(plain.data(), ref.to_float("out")), 1e-2);
  if (net.has_context_tokens()) {
    t2a::nn::TokenInputs without_context;
    without_context.point_offsets = offsets.data();
    net.dit().forward(x.data(), p, c.data(), plain.data(), nullptr, without_context);
    EXPECT_GT(t2a_test::relative_error(plain.data(), ref.to_float("out")), 1e-2);
  }
}

TEST(PointFeatures, EveryIntermediateMatchesPyTorch) { expect_intermediates_match(kPointFeatures); }
TEST(ContextTokens, EveryIntermediateMatchesPyTorch) { expect_intermediates_match(kContextTokens); }
TEST(Correlation, EveryIntermediateMatchesPyTorch) { expect_intermediates_match(kCorrelation); }

void expect_prediction_matches(const std::string& name) {
  const auto& ref = reference(name);
  auto predictor = t2a::predict::TrackPredictor::load(model_path(name), 1);
  ASSERT_TRUE(predictor.network().has_point_features());
  const auto q = ref.to_float("query");
  t2a::Points2f query(static_cast<Eigen::Index>(q.size() / 2), 2);
  for (Eigen::Index i = 0; i < query.rows(); ++i) {
    query(i, 0) = q[static_cast<std::size_t>(2 * i)];
    query(i, 1) = q[static_cast<std::size_t>(2 * i + 1)];
  }
  const int steps = std::stoi(ref.metadata_or("ddim_steps", "5"));
  t2a::diffusion::NoiseTensors nt;
  nt.initial.push_back(ref.to_float("ddim.initial"));
  nt.steps.emplace_back(static_cast<std::size_t>(steps), std::vector<float>(nt.initial[0].size(), 0.f));
  t2a::predict::PredictOptions o;
  o.sampler.kind = t2a::diffusion::SamplerKind::kDDIM;
  o.sampler.spacing = "ddim" + std::to_string(steps);
  o.sampler.clip_x0 = true;
  o.noise = t2a::diffusion::tensor_noise(nt, 16, static_cast<int>(query.rows()));
  const auto tracks = predictor.predict(image("initial_image"), image("goal_image"), query, o);
  const auto expected = ref.to_float("ddim.tracks");
  ASSERT_EQ(tracks.data().size(), expected.size());
  double worst = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    worst = std::max(worst, static_cast<double>(std::abs(tracks.data()[i] - expected[i])));
  }
  std::printf("[ %s ] images -> tracks (DDIM-%d): max |C++ - PyTorch| = %.5f px\n", name.c_str(), steps, worst);
  EXPECT_LT(worst, 0.01);
}

TEST(PointFeatures, ThePredictorMatchesAPyTorchDdimRun) { expect_prediction_matches(kPointFeatures); }
TEST(ContextTokens, ThePredictorMatchesAPyTorchDdimRun) { expect_prediction_matches(kContextTokens); }
TEST(Correlation, ThePredictorMatchesAPyTorchDdimRun) { expect_prediction_matches(kCorrelation); }

template <class E>
std::string load_error(const SafeTensorsWriter& w) {
  try {
    t2a::nn::TrackNetwork::load(t2a_test::to_file(w, "pf(test)"));
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("wrong exception type: ") + e.what();
  }
  return "accepted";
}

TEST(PointFeatures, BadWeightsAreRefusedByName) {
  // An unknown stage, a repeated one.
  EXPECT_NE(load_error<t2a::FormatError>(model_writer({{"point_features", "layer2,layer5"}})).find("'layer5'"),
            std::string::npos);
  EXPECT_NE(load_error<t2a::FormatError>(model_writer({{"point_features", "layer3,layer3"}})).find("twice"),
            std::string::npos);
  // The projection without the metadata that says what it projects.
  EXPECT_NE(load_error<t2a::FormatError>(model_writer({{"point_features", ""}})).find("point_embedder.weight"),
            std::string::npos);
  // Metadata naming fewer stages than the projection was trained on: its shape disagrees, named.
  EXPECT_NE(
      load_error<t2a::ShapeError>(model_writer({{"point_features", "layer2,layer3"}})).find("point_embedder.weight"),
      std::string::npos);
  // Metadata naming point features for weights without the projection.
  SafeTensorsWriter w;
  {
    const auto full = t2a_test::to_file(model_writer(), "pf");
    for (const auto& t : full.tensors()) {
      if (t.name.rfind("point_embedder.", 0) == 0) continue;
      const auto v = full.to_float(t.name);
      w.add_f32(t.name, t.shape, v.data());
    }
    for (const auto& [k, v] : full.metadata()) w.set_metadata(k, v);
  }
  EXPECT_NE(load_error<t2a::NotFoundError>(w).find("point_embedder.weight"), std::string::npos);
}

TEST(ContextTokens, BadWeightsAreRefusedByName) {
  const auto with = [](const std::string& value) { return model_writer({{"context_tokens", value}}, kContextTokens); };
  EXPECT_NE(load_error<t2a::FormatError>(with("layer9")).find("'layer9'"), std::string::npos);
  EXPECT_NE(load_error<t2a::FormatError>(with("layer2,layer3")).find("context_tokens"), std::string::npos);
  // The image-token tensors without the metadata that says which stage they embed.
  EXPECT_NE(load_error<t2a::FormatError>(model_writer({{"context_tokens", ""}}, kContextTokens)).find("context_"),
            std::string::npos);
  // Another stage than the one trained: context_embedder's shape disagrees, named.
  EXPECT_NE(load_error<t2a::ShapeError>(with("layer4")).find("context_embedder.weight"), std::string::npos);
}

TEST(Correlation, BadWeightsAreRefusedByName) {
  const auto with = [](const std::string& value) { return model_writer({{"correlation", value}}, kCorrelation); };
  EXPECT_NE(load_error<t2a::FormatError>(with("layer2,layer7")).find("correlation names 'layer7'"), std::string::npos);
  EXPECT_NE(load_error<t2a::FormatError>(with("layer2,layer2")).find("twice"), std::string::npos);
  // The tensors without the metadata that says which stages they compare.
  EXPECT_NE(load_error<t2a::FormatError>(model_writer({{"correlation", ""}}, kCorrelation)).find("correlation_"),
            std::string::npos);
  // Other stages than those trained: the embedder's width is not their cells, named.
  EXPECT_NE(load_error<t2a::ShapeError>(with("layer3")).find("correlation_embedder.weight"), std::string::npos);
  EXPECT_NE(load_error<t2a::ShapeError>(with("layer1,layer3")).find("correlation_embedder.weight"), std::string::npos);
  // A scale that would make the distributions NaN.
  SafeTensorsWriter w;
  {
    const auto full = t2a_test::to_file(model_writer({}, kCorrelation), "corr");
    for (const auto& t : full.tensors()) {
      auto v = full.to_float(t.name);
      if (t.name == "correlation_scale") v[1] = NAN;
      w.add_f32(t.name, t.shape, v.data());
    }
    for (const auto& [k, v] : full.metadata()) w.set_metadata(k, v);
  }
  EXPECT_NE(load_error<t2a::FormatError>(w).find("correlation_scale"), std::string::npos);
}

TEST(Correlation, AnImageOfAnotherSizeIsRefusedByName) {
  auto net = t2a::nn::TrackNetwork::load(SafeTensors::open(model_path(kCorrelation)));
  const std::vector<float> image(3 * 96 * 96, 100.f);
  std::vector<float> y(static_cast<std::size_t>(net.dit().hidden_size()));
  net.encode(image.data(), image.data(), 96, 96, y.data());  // 12 x 12 + 6 x 6 cells, trained on 16 x 16 + 8 x 8
  const std::vector<float> query = {10.f, 20.f};
  std::vector<float> offset(y.size());
  try {
    net.embed_points(query.data(), 1, offset.data());
    ADD_FAILURE() << "96-px images were accepted";
  } catch (const t2a::ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("correlation_embedder"), std::string::npos) << e.what();
  }
}

TEST(Correlation, TheDistributionPeaksWhereTheLookWent) {
  // A 4 x 4 two-channel goal map: every cell (1, 0) but cell (x 3, y 2), which is (0, 1); the start map is that
  // (0, 1) look everywhere, so the distribution must peak at cell 2 * 4 + 3 and grow sharper with the scale.
  std::vector<float> goal(4 * 4 * 2), start(4 * 4 * 2);
  for (int j = 0; j < 16; ++j) {
    goal[static_cast<std::size_t>(2 * j)] = j == 11 ? 0.f : 1.f;
    goal[static_cast<std::size_t>(2 * j + 1)] = j == 11 ? 1.f : 0.f;
    start[static_cast<std::size_t>(2 * j)] = 0.f;
    start[static_cast<std::size_t>(2 * j + 1)] = 1.f;
  }
  t2a::nn::StageMap g, s;
  g.assign(goal.data(), 4, 4, 2);
  s.assign(start.data(), 4, 4, 2);
  t2a::nn::CorrelationTarget target;
  t2a::nn::prepare_correlation_target(g, target);
  float feature[2], soft[16], sharp[16];
  t2a::nn::correlation_distribution(s, target, 40.f, 70.f, 128, 2.f, feature, soft);
  t2a::nn::correlation_distribution(s, target, 40.f, 70.f, 128, 20.f, feature, sharp);
  double sum = 0;
  for (int j = 0; j < 16; ++j) {
    sum += sharp[j];
    if (j != 11) {
      EXPECT_LT(soft[j], soft[11]);
      EXPECT_FLOAT_EQ(soft[j], soft[0]);  // every other cell looks the same
    }
  }
  EXPECT_NEAR(sum, 1.0, 1e-6);
  EXPECT_GT(sharp[11], 0.99f);
  EXPECT_GT(sharp[11], soft[11]);
  // A flat goal map (every cell alike) gives the uniform distribution, not NaN.
  std::vector<float> flat(4 * 4 * 2, 3.f);
  g.assign(flat.data(), 4, 4, 2);
  t2a::nn::prepare_correlation_target(g, target);
  t2a::nn::correlation_distribution(s, target, 40.f, 70.f, 128, 20.f, feature, sharp);
  for (int j = 0; j < 16; ++j) EXPECT_FLOAT_EQ(sharp[j], 1.f / 16.f);
}

TEST(ContextTokens, AnImageOfAnotherSizeIsRefusedByName) {
  const auto file = SafeTensors::open(model_path(kContextTokens));
  t2a::nn::DiTOptions o;
  o.num_threads = 1;
  auto net = t2a::nn::TrackNetwork::load(file, o);
  const std::vector<float> image(3 * 96 * 96, 100.f);
  std::vector<float> y(static_cast<std::size_t>(net.dit().hidden_size()));
  net.encode(image.data(), image.data(), 96, 96, y.data());  // layer3: 6 x 6 cells, trained on 8 x 8
  std::vector<float> tokens(static_cast<std::size_t>(net.context_token_count()) * y.size());
  try {
    net.embed_context(tokens.data());
    ADD_FAILURE() << "a 6x6 map was accepted";
  } catch (const t2a::ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("context_pos"), std::string::npos) << e.what();
  }
}

TEST(PointFeatures, TheSamplerRefusesAnOffsetOfOtherPoints) {
  auto predictor = t2a::predict::TrackPredictor::load(model_path(), 1);
  std::vector<float> y(static_cast<std::size_t>(predictor.network().dit().hidden_size()));
  std::vector<float> offset(3 * y.size());
  t2a::nn::TokenInputs extra;
  extra.point_offsets = offset.data();
  const auto model = t2a::predict::dit_denoiser(predictor.network().dit(), y.data(), extra, 3);
  std::vector<float> x(16 * 4), out(32 * 4);
  EXPECT_THROW(model(10.f, 1, 4, x.data(), out.data()), t2a::ShapeError);
  EXPECT_THROW(t2a::predict::dit_denoiser(predictor.network().dit(), y.data(), extra, 0), t2a::InvalidArgument);
  t2a::nn::TokenInputs count_without_values;
  count_without_values.context_tokens = 4;
  EXPECT_THROW(t2a::predict::dit_denoiser(predictor.network().dit(), y.data(), count_without_values),
               t2a::InvalidArgument);
}

TEST(PointFeatures, SamplingClampsToTheMapAndInterpolatesCellCentres) {
  t2a::nn::StageMap m;
  const float values[4] = {0.f, 1.f, 10.f, 11.f};  // 2 x 2 map, one channel: row 0 = {0, 1}, row 1 = {10, 11}
  m.assign(values, 2, 2, 1);
  float v = -1;
  t2a::nn::sample_stage_map(m, 32.f, 32.f, 128, &v);  // the centre of cell (0, 0)
  EXPECT_FLOAT_EQ(v, 0.f);
  t2a::nn::sample_stage_map(m, 64.f, 64.f, 128, &v);  // halfway between all four centres
  EXPECT_FLOAT_EQ(v, 5.5f);
  t2a::nn::sample_stage_map(m, 0.f, 128.f, 128, &v);  // clamped to the corner cell (1, 0)
  EXPECT_FLOAT_EQ(v, 10.f);
  EXPECT_EQ(t2a::nn::parse_point_feature_stages("", "f"), std::vector<int>{});
  EXPECT_EQ(t2a::nn::parse_point_feature_stages("layer4, layer1", "f"), (std::vector<int>{3, 0}));
  EXPECT_THROW(t2a::nn::parse_point_feature_stages("layer2,", "f"), t2a::FormatError);
}

}  // namespace

namespace {

// The committed checkpoint with point features and correlation (models/track_small_mw.safetensors) loads and
// predicts finite tracks that start at the queries.
TEST(PointFeatures, TheCommittedCheckpointLoadsAndPredicts) {
  const std::string path = std::string(T2A_TEST_DATA_DIR) + "/../../models/track_small_mw.safetensors";
  auto predictor = t2a::predict::TrackPredictor::load(path, 1);
  ASSERT_TRUE(predictor.network().has_point_features());
  EXPECT_EQ(predictor.network().point_feature_stages(), (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(predictor.network().correlation_stages(), (std::vector<int>{1, 2}));
  EXPECT_EQ(predictor.step_encoding().kind, t2a::predict::StepEncoding::Kind::kDisplacement);
  const auto init = t2a_test::test_image(256, 256, 100, 120), goal = t2a_test::test_image(256, 256, 140, 120);
  const auto query = t2a::default_query_grid(init.size(), 5);
  t2a::predict::PredictOptions o;
  o.sampler.kind = t2a::diffusion::SamplerKind::kDPMSolverPP2M;
  o.sampler.steps = 10;
  const auto tracks = predictor.predict(init, goal, query, o);
  for (Eigen::Index p = 0; p < query.rows(); ++p) {
    EXPECT_EQ(tracks.x(static_cast<int>(p), 0), query(p, 0));
    for (int t = 0; t < tracks.horizon(); ++t) {
      EXPECT_TRUE(std::isfinite(tracks.x(static_cast<int>(p), t)) && std::isfinite(tracks.y(static_cast<int>(p), t)));
    }
  }
}

}  // namespace

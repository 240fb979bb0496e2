// Point features (metadata point_features, nn/point_features.hpp) against the PyTorch twin
// (tools/make_point_feature_reference.py -> tests/data/nn/point_features_ref.safetensors): the encoder maps sampled
// at the queries, the token offsets, every DiT intermediate and a whole DDIM prediction; and bad weights refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "predict_test_util.hpp"
#include "track2act/core/error.hpp"
#include "track2act/io/safetensors.hpp"
#include "track2act/nn/point_features.hpp"
#include "track2act/nn/track_network.hpp"
#include "track2act/predict/track_predictor.hpp"

namespace {

using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;

const SafeTensors& reference() {
  static const SafeTensors ref = SafeTensors::open(t2a_test::nn_data("point_features_ref.safetensors"));
  return ref;
}

// The reference model's weights (generated) and metadata, with metadata entries replaced or (value "") removed.
SafeTensorsWriter model_writer(const std::map<std::string, std::string>& changes = {}) {
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(reference(), w);
  std::map<std::string, std::string> meta =
      nlohmann::json::parse(reference().metadata_or("model_metadata", "{}")).get<std::map<std::string, std::string>>();
  for (const auto& [k, v] : changes) {
    if (v.empty()) {
      meta.erase(k);
    } else {
      meta[k] = v;
    }
  }
  for (const auto& [k, v] : meta) w.set_metadata(k, v);
  return w;
}

std::string model_path() {
  static const std::string path = [] {
    const std::string p = t2a_test::temp_dir() + "/point_features.safetensors";
    model_writer().write(p);
    return p;
  }();
  return path;
}

std::vector<float> planar(const std::string& name) {
  const auto v = reference().to_float(name);  // (128, 128, 3)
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

TEST(PointFeatures, EveryIntermediateMatchesPyTorch) {
  const auto& ref = reference();
  const auto file = SafeTensors::open(model_path());
  t2a::nn::DiTOptions o;
  o.num_threads = 1;
  auto net = t2a::nn::TrackNetwork::load(file, o);
  ASSERT_TRUE(net.has_point_features());
  ASSERT_EQ(net.point_feature_stages(), (std::vector<int>{1, 2, 3}));
  const auto a = planar("initial_image"), b = planar("goal_image");
  const int d = net.dit().hidden_size();
  std::vector<float> y(static_cast<std::size_t>(d));
  net.encode(a.data(), b.data(), 128, 128, y.data());
  t2a_test::expect_parity("point_features.y", y.data(), ref.to_float("y"));

  const auto query = ref.to_float("query");
  const int p = static_cast<int>(query.size() / 2);
  const auto expected_inputs = ref.to_float("point_inputs");
  std::vector<float> inputs(expected_inputs.size());
  net.point_inputs_rows(query.data(), p, inputs.data());
  t2a_test::expect_parity("point_features.inputs", inputs.data(), expected_inputs);
  std::vector<float> offsets(static_cast<std::size_t>(p) * static_cast<std::size_t>(d));
  net.embed_points(query.data(), p, offsets.data());
  t2a_test::expect_parity("point_features.offsets", offsets.data(), ref.to_float("point_offsets"));

  std::vector<float> c(static_cast<std::size_t>(d));
  net.dit().condition(ref.to_float("t")[0], y.data(), c.data());
  std::vector<float> out(static_cast<std::size_t>(net.dit().out_channels()) * static_cast<std::size_t>(p));
  t2a::nn::DiTTrace trace;
  const auto x = ref.to_float("x");
  net.dit().forward(x.data(), p, c.data(), out.data(), &trace, offsets.data());
  t2a_test::expect_parity("point_features.x_embed", trace.x_embed.data(), ref.to_float("x_embed"));
  for (int i = 0; i < net.dit().depth(); ++i) {
    t2a_test::expect_parity("point_features.block" + std::to_string(i), trace.blocks[static_cast<std::size_t>(i)].data(),
                            ref.to_float("block" + std::to_string(i)));
  }
  t2a_test::expect_parity("point_features.out", out.data(), ref.to_float("out"));

  // Without the offsets the output differs: the features reach the tokens.
  std::vector<float> plain(out.size());
  net.dit().forward(x.data(), p, c.data(), plain.data());
  EXPECT_GT(t2a_test::relative_error(plain.data(), ref.to_float("out")), 1e-2);
}

TEST(PointFeatures, ThePredictorMatchesAPyTorchDdimRun) {
  const auto& ref = reference();
  auto predictor = t2a::predict::TrackPredictor::load(model_path(), 1);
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
  o.sampler.kind = t2a::diffusion::SamplerKind::DDIM;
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
  std::printf("[ point features ] images -> tracks (DDIM-%d): max |C++ - PyTorch| = %.5f px\n", steps, worst);
  EXPECT_LT(worst, 0.01);
}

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
  EXPECT_NE(load_error<t2a::ShapeError>(model_writer({{"point_features", "layer2,layer3"}})).find("point_embedder.weight"),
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

TEST(PointFeatures, TheSamplerRefusesAnOffsetOfOtherPoints) {
  auto predictor = t2a::predict::TrackPredictor::load(model_path(), 1);
  std::vector<float> y(static_cast<std::size_t>(predictor.network().dit().hidden_size()));
  std::vector<float> offset(3 * y.size());
  const auto model = t2a::diffusion::dit_model(predictor.network().dit(), y.data(), offset.data(), 3);
  std::vector<float> x(16 * 4), out(32 * 4);
  EXPECT_THROW(model(10.f, 1, 4, x.data(), out.data()), t2a::ShapeError);
  EXPECT_THROW(t2a::diffusion::dit_model(predictor.network().dit(), y.data(), offset.data(), 0), t2a::InvalidArgument);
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

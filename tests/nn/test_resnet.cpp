// ResNet18-GN parity with the PyTorch reference: stem, every layer and both embeddings within 1e-4.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <track2act/nn/resnet.hpp>
#include "nn_test_util.hpp"

namespace {

using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;
using t2a::nn::ResNet18GN;
using t2a_test::expect_parity;

// NCHW (C, H, W) reference -> channel-last (H*W, C).
std::vector<float> to_hwc(const std::vector<float>& chw, int c, int hw) {
  std::vector<float> out(chw.size());
  for (int q = 0; q < c; ++q) {
    for (int p = 0; p < hw; ++p) out[static_cast<std::size_t>(p) * c + q] = chw[static_cast<std::size_t>(q) * hw + p];
  }
  return out;
}

TEST(ResNet18GN, MatchesPyTorchAtEveryStage) {
  const auto ref = SafeTensors::open(t2a_test::nn_data("resnet_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w, "vision_encoder.");
  const auto file = t2a_test::to_file(w, "resnet(generated)");
  ResNet18GN net = ResNet18GN::load(file, "vision_encoder.", false, std::make_shared<t2a::ThreadPool>(2));
  const auto images = ref.to_float("images");  // uint8 values 0..255
  ASSERT_EQ(images.size(), 2u * 3 * 128 * 128);
  const auto expected = ref.to_float("embedding");
  for (int i = 0; i < 2; ++i) {
    std::vector<float> emb(512);
    t2a::nn::ResNetTrace trace;
    net.forward(images.data() + static_cast<std::size_t>(i) * 3 * 128 * 128, 128, 128, emb.data(), &trace);
    const std::vector<float> e(expected.begin() + i * 512, expected.begin() + (i + 1) * 512);
    expect_parity("resnet.embedding" + std::to_string(i), emb.data(), e);
    if (i != 1) continue;
    expect_parity("resnet.stem", trace.stem.data(), to_hwc(ref.to_float("image1.stem"), 64, 32 * 32));
    const int channels[4] = {64, 128, 256, 512};
    const int sizes[4] = {32, 16, 8, 4};
    ASSERT_EQ(trace.layers.size(), 4u);
    for (int l = 0; l < 4; ++l) {
      const std::string name = "image1.layer" + std::to_string(l + 1);
      EXPECT_EQ(trace.heights[static_cast<std::size_t>(l) + 1], sizes[l]);
      expect_parity("resnet." + name.substr(7), trace.layers[static_cast<std::size_t>(l)].data(),
                    to_hwc(ref.to_float(name), channels[l], sizes[l] * sizes[l]));
    }
  }
}

// forward_batch (both images side by side, or one after another where the pool has more threads than images) gives
// the reference embeddings and keeps the same stage maps as forward.
TEST(ResNet18GN, BatchOfTwoImagesMatchesPyTorchAndKeepsTheMaps) {
  const auto ref = SafeTensors::open(t2a_test::nn_data("resnet_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w, "vision_encoder.");
  const auto file = t2a_test::to_file(w, "resnet(generated)");
  const auto images = ref.to_float("images");
  ASSERT_EQ(images.size(), 2u * 3 * 128 * 128);
  const auto expected = ref.to_float("embedding");
  for (const int threads : {1, 2, 3}) {
    ResNet18GN net = ResNet18GN::load(file, "vision_encoder.", false, std::make_shared<t2a::ThreadPool>(threads));
    std::vector<float> emb(2 * 512);
    t2a::nn::StageMaps keep[2];
    for (auto& k : keep) k.wanted = {false, true, false, true};
    const t2a::nn::EncoderImage batch[2] = {{images.data(), emb.data(), &keep[0]},
                                            {images.data() + 3 * 128 * 128, emb.data() + 512, &keep[1]}};
    for (int rep = 0; rep < 2; ++rep) net.forward_batch(batch, 2, 128, 128);
    expect_parity("resnet.batch" + std::to_string(threads), emb.data(), expected);
    t2a::nn::StageMaps single;
    single.wanted = keep[1].wanted;
    std::vector<float> one(512);
    net.forward(images.data() + 3 * 128 * 128, 128, 128, one.data(), nullptr, &single);
    for (int stage : {1, 3}) {
      const auto& a = keep[1].maps[static_cast<std::size_t>(stage)];
      const auto& b = single.maps[static_cast<std::size_t>(stage)];
      ASSERT_EQ(a.height, b.height);
      ASSERT_EQ(a.channels, b.channels);
      const std::size_t n = static_cast<std::size_t>(a.height) * a.width * a.channels;
      for (std::size_t i = 0; i < n; ++i) ASSERT_NEAR(a.values.data()[i], b.values.data()[i], 1e-5f) << stage;
    }
  }
}

TEST(ResNet18GN, NarrowWidthMatchesPyTorch) {
  const auto ref = SafeTensors::open(t2a_test::nn_data("resnet16_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  ResNet18GN net = ResNet18GN::load(t2a_test::to_file(w, "resnet16(generated)"));
  ASSERT_EQ(net.width(), 16);
  ASSERT_EQ(net.embedding_size(), 128);
  const auto images = ref.to_float("images");
  std::vector<float> emb(128);
  t2a::nn::ResNetTrace trace;
  net.forward(images.data(), 128, 128, emb.data(), &trace);
  expect_parity("resnet16.embedding", emb.data(), ref.to_float("embedding"));
  expect_parity("resnet16.stem", trace.stem.data(), to_hwc(ref.to_float("image0.stem"), 16, 32 * 32));
  expect_parity("resnet16.layer4", trace.layers.back().data(), to_hwc(ref.to_float("image0.layer4"), 128, 4 * 4));
}

TEST(ResNet18GN, AWidthGroupNormCannotSplitIsRefusedByName) {
  SafeTensorsWriter w;
  for (const auto& [name, shape] : ResNet18GN::tensor_shapes(16)) {
    auto s = shape;
    if (name == "conv1.weight") s[0] = 24;
    std::size_t n = 1;
    for (auto d : s) n *= static_cast<std::size_t>(d);
    const std::vector<float> zeros(n);
    w.add_f32(name, s, zeros.data());
  }
  try {
    ResNet18GN::load(t2a_test::to_file(w, "resnet24"));
    ADD_FAILURE() << "width 24 was accepted";
  } catch (const t2a::ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("conv1.weight"), std::string::npos) << e.what();
  }
}

TEST(ResNet18GN, RefusesMissingAndExtraTensorsByName) {
  const auto ref = SafeTensors::open(t2a_test::nn_data("resnet_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  const float one = 1.f;
  w.add_f32("fc.weight", {1}, &one);
  const auto file = t2a_test::to_file(w, "resnet+fc");
  try {
    ResNet18GN::load(file);
    ADD_FAILURE() << "an unexpected tensor was accepted";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("fc.weight"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(ResNet18GN::load(file, "", true));
  // Under a prefix that is not there: the missing tensor is named.
  try {
    ResNet18GN::load(file, "vision_encoder.", true);
    ADD_FAILURE() << "a missing tensor was accepted";
  } catch (const t2a::NotFoundError& e) {
    EXPECT_NE(std::string(e.what()).find("vision_encoder.conv1.weight"), std::string::npos) << e.what();
  }
}

}  // namespace

// Pool grid g: torch.flatten(adaptive_avg_pool2d(layer4, g), 1), channel-major, from the layer4 map (itself
// checked against PyTorch above); with g equal to the map's size the embedding is layer4 itself.
TEST(ResNet18GN, PoolGridIsAdaptiveAveragePoolingFlattenedChannelMajor) {
  const auto ref = SafeTensors::open(t2a_test::nn_data("resnet16_ref.safetensors"));
  SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  ResNet18GN net = ResNet18GN::load(t2a_test::to_file(w, "resnet16(generated)"));
  const auto images = ref.to_float("images");
  struct Case {
    int h, w, g;
  };
  for (const Case c : {Case{128, 128, 4}, Case{128, 128, 3}, Case{96, 128, 2}}) {
    net.set_pool_grid(c.g);
    ASSERT_EQ(net.embedding_size(), 128 * c.g * c.g);
    std::vector<float> emb(static_cast<std::size_t>(net.embedding_size()), -1.f);
    t2a::nn::ResNetTrace trace;
    net.forward(images.data(), c.h, c.w, emb.data(), &trace);  // 96x128: the same buffer read as 96 rows
    const auto& map = trace.layers.back();                     // (hh * ww, 128) channel-last
    const int hh = trace.heights.back(), ww = trace.widths.back();
    for (int q = 0; q < 128; ++q) {
      for (int i = 0; i < c.g; ++i) {
        for (int j = 0; j < c.g; ++j) {
          const int r0 = static_cast<int>(std::floor(double(i) * hh / c.g));
          const int r1 = static_cast<int>(std::ceil(double(i + 1) * hh / c.g));
          const int c0 = static_cast<int>(std::floor(double(j) * ww / c.g));
          const int c1 = static_cast<int>(std::ceil(double(j + 1) * ww / c.g));
          double sum = 0;
          for (int r = r0; r < r1; ++r) {
            for (int col = c0; col < c1; ++col) sum += map(r * ww + col, q);
          }
          const float expected = static_cast<float>(sum / ((r1 - r0) * (c1 - c0)));
          EXPECT_NEAR(emb[static_cast<std::size_t>((q * c.g + i) * c.g + j)], expected,
                      1e-4f * (1 + std::abs(expected)))
              << c.h << "x" << c.w << " g " << c.g << " channel " << q << " cell " << i << "," << j;
        }
      }
    }
    if (c.g == 4 && c.h == 128) {
      EXPECT_EQ(emb[static_cast<std::size_t>(5 * 16 + 2 * 4 + 3)], map(2 * 4 + 3, 5));  // one cell: a copy
    }
  }
  EXPECT_THROW(net.set_pool_grid(0), t2a::InvalidArgument);
}

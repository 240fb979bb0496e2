// Loads a converted checkpoint (encoder + DiT) and compares one prediction step with a PyTorch reference:
//   t2a_nn_load_checkpoint MODEL.safetensors REF.safetensors [TOLERANCE [fp32|bf16|auto]]
// REF holds images (2, 3, 128, 128), x (2H, P), t (1) and out (out_channels, P). Exit 0 when within TOLERANCE
// (default 1e-4) relative; the network runs at the given precision (default fp32).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <vector>

#include <track2act/nn/track_network.hpp>

int main(int argc, char** argv) {
  if (argc < 3 || argc > 5) {
    std::fprintf(stderr, "usage: %s MODEL.safetensors REF.safetensors [TOLERANCE [fp32|bf16|auto]]\n", argv[0]);
    return 2;
  }
  try {
    const double tolerance = argc > 3 ? std::atof(argv[3]) : 1e-4;
    t2a::nn::DiTOptions options;
    options.precision = argc > 4 ? t2a::nn::parse_precision(argv[4]) : t2a::nn::Precision::fp32;
    const auto model_file = t2a::io::SafeTensors::open(argv[1]);
    const auto ref = t2a::io::SafeTensors::open(argv[2]);
    auto net = t2a::nn::TrackNetwork::load(model_file, options);
    const auto images = ref.to_float("images");
    const auto x = ref.to_float("x");
    const float t = ref.to_float("t").at(0);
    const auto expected = ref.to_float("out");
    const int p = static_cast<int>(ref.info("x").shape.at(1));
    std::vector<float> y(static_cast<std::size_t>(net.dit().hidden_size()));
    net.encode(images.data(), images.data() + 3 * 128 * 128, 128, 128, y.data());
    std::vector<float> out(expected.size());
    net.forward(x.data(), p, t, y.data(), out.data());
    double diff = 0, scale = 0;
    for (std::size_t i = 0; i < out.size(); ++i) {
      diff = std::max(diff, std::abs(double(out[i]) - expected[i]));
      scale = std::max(scale, std::abs(double(expected[i])));
    }
    const double rel = diff / scale;
    std::printf("depth %d, hidden %d, heads %d, %s: max relative error %.3e\n", net.dit().depth(),
                net.dit().hidden_size(), net.dit().num_heads(), t2a::nn::to_string(net.dit().precision()), rel);
    return rel < tolerance ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}

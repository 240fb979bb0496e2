// The whole track-prediction network of one checkpoint: the ResNet18-GN encoder (`vision_encoder.*`) and the DiT,
// loaded from one safetensors file (tools/convert_checkpoint.py) with every tensor accounted for.
// Use: y = encode(I0, G) once per prediction, then forward(x, t, y) once per sampling step.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "track2act/core/thread_pool.hpp"
#include "track2act/io/safetensors.hpp"
#include "track2act/nn/dit.hpp"
#include "track2act/nn/resnet.hpp"
#include "track2act/nn/weights.hpp"

namespace t2a::nn {

class TrackNetwork {
 public:
  // Loads encoder and DiT; `options.prefix` is the DiT's prefix, the encoder's is prefix + "vision_encoder.".
  // A file without the encoder is accepted (encode() then throws); unknown tensors are refused unless allowed.
  static TrackNetwork load(const io::SafeTensors& file, DiTOptions options = {}) {
    if (!options.pool) options.pool = std::make_shared<ThreadPool>(options.num_threads);
    WeightStore store(file);
    TrackNetwork net;
    net.dit_.load_from(store, options);
    const std::string enc = options.prefix + "vision_encoder.";
    net.has_encoder_ = store.contains(enc + "conv1.weight");
    if (net.has_encoder_) {
      net.encoder_.load_from(store, enc);
      net.encoder_.set_thread_pool(options.pool);
      const int g = metadata_positive_int(file, "encoder_pool_grid", 1);
      if (g > 64) {
        throw FormatError(file.source() + ": metadata encoder_pool_grid is " + std::to_string(g) + ", at most 64");
      }
      net.encoder_.set_pool_grid(g);
    }
    store.check_all_used(options.allow_extra_tensors, "the Track2Act network");
    if (net.has_encoder_ && net.dit_.label_size() != 2 * net.encoder_.embedding_size()) {
      throw ShapeError(file.source() + ": y_embedder takes " + std::to_string(net.dit_.label_size()) +
                       " values, the encoder gives 2 x " + std::to_string(net.encoder_.embedding_size()));
    }
    return net;
  }

  bool has_encoder() const { return has_encoder_; }
  ResNet18GN& encoder() { return encoder_; }
  DiT& dit() { return dit_; }

  // y (D) = y_embedder(concat(encoder(image0), encoder(goal))); images (3, h, w) planar, values 0..255.
  void encode(const float* image0_chw, const float* goal_chw, int h, int w, float* y) {
    if (!has_encoder_) throw NotFoundError("TrackNetwork::encode: the weights hold no 'vision_encoder' tensors");
    const std::size_t e = static_cast<std::size_t>(encoder_.embedding_size());
    z_.resize(2 * e);
    encoder_.forward(image0_chw, h, w, z_.data());
    encoder_.forward(goal_chw, h, w, z_.data() + e);
    dit_.embed_label(z_.data(), y);
  }

  // out (out_channels, P) = DiT(x (2H, P), t_embedder(t) + y).
  void forward(const float* x, int p, float t, const float* y, float* out) { dit_.forward(x, p, t, y, out); }

 private:
  ResNet18GN encoder_;
  DiT dit_;
  bool has_encoder_ = false;
  std::vector<float> z_;
};

}  // namespace t2a::nn

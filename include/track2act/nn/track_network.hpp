// The whole track-prediction network of one checkpoint: the ResNet18-GN encoder (`vision_encoder.*`) and the DiT,
// loaded from one safetensors file (tools/convert_checkpoint.py) with every tensor accounted for.
// Use: y = encode(I0, G) once per prediction, then forward(x, t, y) once per sampling step.
// Weights whose metadata names point_features (nn/point_features.hpp) also hold `point_embedder`: then encode keeps
// the named encoder maps of both images and embed_points(queries) gives the token offsets forward adds.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "track2act/core/thread_pool.hpp"
#include "track2act/io/safetensors.hpp"
#include "track2act/nn/dit.hpp"
#include "track2act/nn/layers.hpp"
#include "track2act/nn/point_features.hpp"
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
    net.load_point_features(store, options.prefix);
    store.check_all_used(options.allow_extra_tensors, "the Track2Act network");
    if (net.has_encoder_ && net.dit_.label_size() != 2 * net.encoder_.embedding_size()) {
      throw ShapeError(file.source() + ": y_embedder takes " + std::to_string(net.dit_.label_size()) +
                       " values, the encoder gives 2 x " + std::to_string(net.encoder_.embedding_size()));
    }
    return net;
  }

  bool has_encoder() const { return has_encoder_; }
  bool has_point_features() const { return !point_stages_.empty(); }
  const std::vector<int>& point_feature_stages() const { return point_stages_; }  // 0..3 = layer1..layer4
  ResNet18GN& encoder() { return encoder_; }
  DiT& dit() { return dit_; }

  // y (D) = y_embedder(concat(encoder(image0), encoder(goal))); images (3, h, w) planar, values 0..255.
  void encode(const float* image0_chw, const float* goal_chw, int h, int w, float* y) {
    if (!has_encoder_) throw NotFoundError("TrackNetwork::encode: the weights hold no 'vision_encoder' tensors");
    const std::size_t e = static_cast<std::size_t>(encoder_.embedding_size());
    z_.resize(2 * e);
    StageMaps* keep0 = has_point_features() ? &maps_[0] : nullptr;
    StageMaps* keep1 = has_point_features() ? &maps_[1] : nullptr;
    encoder_.forward(image0_chw, h, w, z_.data(), nullptr, keep0);
    encoder_.forward(goal_chw, h, w, z_.data() + e, nullptr, keep1);
    encoded_size_ = has_point_features() ? h : 0;
    encoded_width_ = w;
    dit_.embed_label(z_.data(), y);
  }

  // Point features: the token offsets (P, D) row-major of the last encode()'s images at `query_xy` (P x, y pairs
  // in pixels of those images), i.e. point_embedder([start maps, goal maps] sampled at each point).
  void embed_points(const float* query_xy, int p, float* offset) {
    if (!has_point_features()) throw InvalidArgument("TrackNetwork::embed_points: the weights have no point features");
    if (encoded_size_ == 0) throw InvalidArgument("TrackNetwork::embed_points: call encode() first");
    if (encoded_size_ != encoded_width_) {
      throw InvalidArgument("TrackNetwork::embed_points: point features need square images, got " +
                            std::to_string(encoded_width_) + "x" + std::to_string(encoded_size_));
    }
    if (p < 1) throw InvalidArgument("TrackNetwork::embed_points: no points");
    const std::size_t f = static_cast<std::size_t>(point_embedder_.in_features());
    float* in = point_inputs_.reserve(static_cast<std::size_t>(p) * f);
    point_inputs_rows(query_xy, p, in);
    float* scratch = point_scratch_.reserve(packed_a_size(p, static_cast<int>(f)));
    point_embedder_.forward(in, p, offset, scratch, dit_.thread_pool().get());
  }

  // The point embedder's inputs (P, 2F): row p = [start maps, goal maps] sampled at point p (for tests).
  void point_inputs_rows(const float* query_xy, int p, float* rows) const {
    const std::size_t f = static_cast<std::size_t>(point_embedder_.in_features());
    for (int i = 0; i < p; ++i) {
      float* row = rows + static_cast<std::size_t>(i) * f;
      const float x = query_xy[2 * static_cast<std::size_t>(i)], y = query_xy[2 * static_cast<std::size_t>(i) + 1];
      for (const StageMaps& image : maps_) {
        for (const int s : point_stages_) {
          const StageMap& m = image.maps[static_cast<std::size_t>(s)];
          sample_stage_map(m, x, y, encoded_size_, row);
          row += m.channels;
        }
      }
    }
  }

  // out (out_channels, P) = DiT(x (2H, P), t_embedder(t) + y), plus the token offset of embed_points when given.
  void forward(const float* x, int p, float t, const float* y, float* out, const float* token_offset = nullptr) {
    dit_.forward(x, p, t, y, out, token_offset);
  }

 private:
  // Metadata point_features -> the stages to keep and `point_embedder` (D, 2F), F = their channels.
  void load_point_features(WeightStore& store, const std::string& prefix) {
    const io::SafeTensors& file = store.file();
    point_stages_ = parse_point_feature_stages(file.metadata_or("point_features", ""), file.source());
    const std::string name = prefix + "point_embedder";
    if (point_stages_.empty()) {
      if (store.contains(name + ".weight")) {
        throw FormatError(file.source() + ": tensor '" + name + ".weight' but no metadata point_features naming the "
                                          "encoder stages it projects");
      }
      return;
    }
    if (!has_encoder_) {
      throw FormatError(file.source() + ": metadata point_features needs the 'vision_encoder' tensors");
    }
    int f = 0;
    for (const int s : point_stages_) {
      f += encoder_.width() << s;  // layer k has width * 2^(k-1) channels
      maps_[0].wanted[static_cast<std::size_t>(s)] = true;
      maps_[1].wanted[static_cast<std::size_t>(s)] = true;
    }
    point_embedder_.load(store, name, 2 * f, dit_.hidden_size());
  }

  ResNet18GN encoder_;
  DiT dit_;
  bool has_encoder_ = false;
  std::vector<float> z_;
  std::vector<int> point_stages_;
  Linear point_embedder_;
  StageMaps maps_[2];  // start, goal
  int encoded_size_ = 0;
  int encoded_width_ = 0;
  FloatBuffer point_inputs_, point_scratch_;
};

}  // namespace t2a::nn

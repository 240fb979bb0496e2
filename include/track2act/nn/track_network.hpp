// The whole track-prediction network of one checkpoint: the ResNet18-GN encoder (`vision_encoder.*`) and the DiT,
// loaded from one safetensors file (tools/convert_checkpoint.py) with every tensor accounted for.
// Use: y = encode(I0, G) once per prediction, then forward(x, t, y) once per sampling step.
// The small models' extensions, declared in the metadata: point_features (nn/point_features.hpp) adds
// `point_embedder`, and encode keeps the named encoder maps of both images so that embed_points(queries) gives the
// point tokens' offsets; context_tokens = one stage adds `context_embedder` (D, C), `context_pos` (h w, D) and
// `context_type` (2, D), and embed_context gives 2 h w image tokens (start image first, cell = y w + x):
// context_embedder(map cell) + context_pos[cell] + context_type[image], which the DiT appends after the points;
// correlation = stages adds `correlation_embedder` (D, sum h w) and `correlation_scale` (stages), and embed_points
// adds correlation_embedder(the points' correlation distributions over the goal maps' cells) to the offsets.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <track2act/core/thread_pool.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/point_features.hpp>
#include <track2act/nn/resnet.hpp>
#include <track2act/nn/weights.hpp>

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
      net.encoder_.set_precision(options.precision);
    }
    net.load_point_features(store, options.prefix);
    net.load_context_tokens(store, options.prefix);
    net.load_correlation(store, options.prefix);
    store.check_all_used(options.allow_extra_tensors, "the Track2Act network");
    if (net.has_encoder_ && net.dit_.label_size() != 2 * net.encoder_.embedding_size()) {
      throw ShapeError(file.source() + ": y_embedder takes " + std::to_string(net.dit_.label_size()) +
                       " values, the encoder gives 2 x " + std::to_string(net.encoder_.embedding_size()));
    }
    return net;
  }

  bool has_encoder() const { return has_encoder_; }
  bool has_point_features() const { return !point_stages_.empty(); }
  bool has_context_tokens() const { return context_stage_ >= 0; }
  bool has_correlation() const { return !correlation_stages_.empty(); }
  bool has_point_inputs() const { return has_point_features() || has_correlation(); }  // embed_points gives offsets
  int context_token_count() const { return 2 * context_cells_; }                       // K: start and goal image cells
  const std::vector<int>& point_feature_stages() const { return point_stages_; }       // 0..3 = layer1..layer4
  const std::vector<int>& correlation_stages() const { return correlation_stages_; }
  ResNet18GN& encoder() { return encoder_; }
  DiT& dit() { return dit_; }

  // y (D) = y_embedder(concat(encoder(image0), encoder(goal))); images (3, h, w) planar, values 0..255.
  void encode(const float* image0_chw, const float* goal_chw, int h, int w, float* y) {
    if (!has_encoder_) throw NotFoundError("TrackNetwork::encode: the weights hold no 'vision_encoder' tensors");
    const std::size_t e = static_cast<std::size_t>(encoder_.embedding_size());
    z_.resize(2 * e);
    const bool keep = has_point_inputs() || has_context_tokens();
    const EncoderImage images[2] = {{image0_chw, z_.data(), keep ? &maps_[0] : nullptr},
                                    {goal_chw, z_.data() + e, keep ? &maps_[1] : nullptr}};
    encoder_.forward_batch(images, 2, h, w);
    encoded_size_ = keep ? h : 0;
    encoded_width_ = w;
    for (std::size_t k = 0; k < correlation_stages_.size(); ++k) {
      prepare_correlation_target(maps_[1].maps[static_cast<std::size_t>(correlation_stages_[k])], targets_[k]);
    }
    dit_.embed_label(z_.data(), y);
  }

  // The point tokens' offsets (P, D) row-major of the last encode()'s images at `query_xy` (P x, y pairs in pixels
  // of those images): point_embedder([start maps, goal maps] sampled at each point) with point features, plus
  // correlation_embedder(correlation_inputs_rows) with correlation.
  void embed_points(const float* query_xy, int p, float* offset) {
    if (!has_point_inputs()) {
      throw InvalidArgument("TrackNetwork::embed_points: the weights have neither point features nor correlation");
    }
    if (encoded_size_ == 0) throw InvalidArgument("TrackNetwork::embed_points: call encode() first");
    if (encoded_size_ != encoded_width_) {
      throw InvalidArgument("TrackNetwork::embed_points: point features need square images, got " +
                            std::to_string(encoded_width_) + "x" + std::to_string(encoded_size_));
    }
    if (p < 1) throw InvalidArgument("TrackNetwork::embed_points: no points");
    const std::size_t d = static_cast<std::size_t>(dit_.hidden_size());
    const std::size_t n = static_cast<std::size_t>(p) * d;
    if (has_point_features()) {
      const std::size_t f = static_cast<std::size_t>(point_embedder_.in_features());
      float* in = point_inputs_.reserve(static_cast<std::size_t>(p) * f);
      point_inputs_rows(query_xy, p, in);
      float* scratch = point_scratch_.reserve(packed_a_size(p, static_cast<int>(f)));
      point_embedder_.forward(in, p, offset, scratch, dit_.thread_pool().get());
    } else {
      std::fill(offset, offset + n, 0.f);
    }
    if (has_correlation()) {
      const int cells = correlation_embedder_.in_features();
      float* in = point_inputs_.reserve(static_cast<std::size_t>(p) * static_cast<std::size_t>(cells));
      correlation_inputs_rows(query_xy, p, in);
      float* scratch = point_scratch_.reserve(packed_a_size(p, cells));
      float* added = correlation_out_.reserve(n);
      correlation_embedder_.forward(in, p, added, scratch, dit_.thread_pool().get());
      for (std::size_t i = 0; i < n; ++i) offset[i] += added[i];
    }
  }

  // The correlation embedder's inputs (P, sum h w): row p = each correlation stage's distribution over the goal
  // map's cells for point p (nn::correlation_distribution) times its number of cells (mean 1: inputs of the size of
  // the other features), stages in the metadata's order (for tests too).
  void correlation_inputs_rows(const float* query_xy, int p, float* rows) {
    if (!has_correlation())
      throw InvalidArgument("TrackNetwork::correlation_inputs_rows: the weights have no correlation");
    if (encoded_size_ == 0) throw InvalidArgument("TrackNetwork::correlation_inputs_rows: call encode() first");
    std::size_t cells = 0, channels = 0;
    for (const CorrelationTarget& t : targets_) {
      cells += static_cast<std::size_t>(t.cells);
      channels = std::max(channels, static_cast<std::size_t>(t.channels));
    }
    if (cells != static_cast<std::size_t>(correlation_embedder_.in_features())) {
      throw ShapeError("TrackNetwork: correlation_embedder takes " +
                       std::to_string(correlation_embedder_.in_features()) + " cells, the images give " +
                       std::to_string(cells) + " (the model was trained on other image sizes)");
    }
    float* feature = correlation_feature_.reserve(channels);
    for (int i = 0; i < p; ++i) {
      float* row = rows + static_cast<std::size_t>(i) * cells;
      const float x = query_xy[2 * static_cast<std::size_t>(i)], y = query_xy[2 * static_cast<std::size_t>(i) + 1];
      for (std::size_t k = 0; k < targets_.size(); ++k) {
        const StageMap& start = maps_[0].maps[static_cast<std::size_t>(correlation_stages_[k])];
        correlation_distribution(start, targets_[k], x, y, encoded_size_, correlation_scale_[k], feature, row);
        const float cells_k = static_cast<float>(targets_[k].cells);
        for (int j = 0; j < targets_[k].cells; ++j) row[j] *= cells_k;
        row += targets_[k].cells;
      }
    }
  }

  // Context tokens: the image tokens (context_token_count(), D) row-major of the last encode()'s images.
  void embed_context(float* tokens) {
    if (!has_context_tokens()) throw InvalidArgument("TrackNetwork::embed_context: the weights have no context tokens");
    if (encoded_size_ == 0) throw InvalidArgument("TrackNetwork::embed_context: call encode() first");
    const std::size_t d = static_cast<std::size_t>(dit_.hidden_size());
    const std::size_t cells = static_cast<std::size_t>(context_cells_);
    for (std::size_t k = 0; k < 2; ++k) {
      const StageMap& m = maps_[k].maps[static_cast<std::size_t>(context_stage_)];
      if (static_cast<std::size_t>(m.height) * static_cast<std::size_t>(m.width) != cells) {
        throw ShapeError("TrackNetwork::embed_context: context_pos holds " + std::to_string(cells) +
                         " cells, the image gives a " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                         " map (the model was trained on other image sizes)");
      }
      float* out = tokens + k * cells * d;
      float* scratch = context_scratch_.reserve(packed_a_size(static_cast<int>(cells), m.channels));
      context_embedder_.forward(m.values.data(), static_cast<int>(cells), out, scratch, dit_.thread_pool().get());
      for (std::size_t i = 0; i < cells; ++i) {
        for (std::size_t j = 0; j < d; ++j) out[i * d + j] += context_pos_[i * d + j] + context_type_[k * d + j];
      }
    }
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

  // out (out_channels, P) = DiT(x (2H, P), t_embedder(t) + y), with the extensions' token inputs (embed_points,
  // embed_context) when the weights have them.
  void forward(const float* x, int p, float t, const float* y, float* out, const TokenInputs& extra = {}) {
    dit_.forward(x, p, t, y, out, extra);
  }

 private:
  // Metadata point_features -> the stages to keep and `point_embedder` (D, 2F), F = their channels.
  void load_point_features(WeightStore& store, const std::string& prefix) {
    const io::SafeTensors& file = store.file();
    point_stages_ = parse_point_feature_stages(file.metadata_or("point_features", ""), file.source());
    const std::string name = prefix + "point_embedder";
    if (point_stages_.empty()) {
      if (store.contains(name + ".weight")) {
        throw FormatError(file.source() + ": tensor '" + name +
                          ".weight' but no metadata point_features naming the "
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

  // Metadata context_tokens -> the stage whose maps become tokens, `context_embedder`, `context_pos`, `context_type`.
  void load_context_tokens(WeightStore& store, const std::string& prefix) {
    const io::SafeTensors& file = store.file();
    const std::string text = file.metadata_or("context_tokens", "");
    const std::string embedder = prefix + "context_embedder";
    if (text.empty() || text == "none") {
      for (const std::string& name : {embedder + ".weight", prefix + "context_pos", prefix + "context_type"}) {
        if (store.contains(name)) {
          throw FormatError(file.source() + ": tensor '" + name +
                            "' but no metadata context_tokens naming the "
                            "encoder stage whose maps become tokens");
        }
      }
      return;
    }
    const std::vector<int> stage = parse_point_feature_stages(text, file.source());
    if (stage.size() != 1) {
      throw FormatError(file.source() + ": metadata context_tokens is '" + text + "', expected one of layer1..layer4");
    }
    if (!has_encoder_)
      throw FormatError(file.source() + ": metadata context_tokens needs the 'vision_encoder' tensors");
    context_stage_ = stage[0];
    maps_[0].wanted[static_cast<std::size_t>(context_stage_)] = true;
    maps_[1].wanted[static_cast<std::size_t>(context_stage_)] = true;
    const int d = dit_.hidden_size();
    context_embedder_.load(store, embedder, encoder_.width() << context_stage_, d);
    const auto& pos = store.shape(prefix + "context_pos");
    if (pos.size() != 2 || pos[0] < 1 || pos[0] > 65536 || pos[1] != d) {
      throw ShapeError(file.source() + ": tensor '" + prefix + "context_pos' has shape " + io::shape_string(pos) +
                       ", expected (cells, " + std::to_string(d) + ")");
    }
    context_cells_ = static_cast<int>(pos[0]);
    context_pos_ = store.take(prefix + "context_pos", {context_cells_, d});
    context_type_ = store.take(prefix + "context_type", {2, d});
  }

  // Metadata correlation -> the stages to compare, `correlation_embedder` (D, sum h w) and `correlation_scale`.
  // The cells are those of a square image whose layer1 map has m cells a side (m / 2^s at stage s): the embedder's
  // width must be such a sum, so that a file whose shapes disagree with its stages is refused here.
  void load_correlation(WeightStore& store, const std::string& prefix) {
    const io::SafeTensors& file = store.file();
    const std::string text = file.metadata_or("correlation", "");
    const std::string embedder = prefix + "correlation_embedder", scale = prefix + "correlation_scale";
    correlation_stages_ = parse_point_feature_stages(text, file.source(), "correlation");
    if (correlation_stages_.empty()) {
      for (const std::string& name : {embedder + ".weight", scale}) {
        if (store.contains(name)) {
          throw FormatError(file.source() + ": tensor '" + name +
                            "' but no metadata correlation naming the "
                            "encoder stages it compares");
        }
      }
      return;
    }
    if (!has_encoder_) throw FormatError(file.source() + ": metadata correlation needs the 'vision_encoder' tensors");
    const auto& shape = store.shape(embedder + ".weight");
    const int d = dit_.hidden_size();
    const int deepest = *std::max_element(correlation_stages_.begin(), correlation_stages_.end());
    bool fits = false;
    if (shape.size() == 2 && shape[0] == d) {
      for (std::int64_t m = std::int64_t{1} << deepest; m <= 4096 && !fits; m += std::int64_t{1} << deepest) {
        std::int64_t cells = 0;
        for (const int s : correlation_stages_) cells += (m >> s) * (m >> s);
        fits = cells == shape[1];
      }
    }
    if (!fits) {
      throw ShapeError(file.source() + ": tensor '" + embedder + ".weight' has shape " + io::shape_string(shape) +
                       ", expected (" + std::to_string(d) + ", the cells of the stages of metadata correlation '" +
                       text + "')");
    }
    correlation_embedder_.load(store, embedder, static_cast<int>(shape[1]), d);
    const int stages = static_cast<int>(correlation_stages_.size());
    correlation_scale_ = store.take(scale, {stages});
    for (const float v : correlation_scale_) {
      if (!std::isfinite(v) || std::fabs(v) > 1000.f) {
        throw FormatError(file.source() + ": tensor '" + scale + "' holds " + std::to_string(v) +
                          ", expected finite scales of at most 1000");
      }
    }
    for (const int s : correlation_stages_) {
      maps_[0].wanted[static_cast<std::size_t>(s)] = true;
      maps_[1].wanted[static_cast<std::size_t>(s)] = true;
    }
    targets_.resize(correlation_stages_.size());
  }

  ResNet18GN encoder_;
  DiT dit_;
  bool has_encoder_ = false;
  std::vector<float> z_;
  std::vector<int> point_stages_;
  Linear point_embedder_;
  int context_stage_ = -1;
  int context_cells_ = 0;
  Linear context_embedder_;
  std::vector<float> context_pos_, context_type_;
  FloatBuffer context_scratch_;
  StageMaps maps_[2];  // start, goal
  int encoded_size_ = 0;
  int encoded_width_ = 0;
  FloatBuffer point_inputs_, point_scratch_;
  std::vector<int> correlation_stages_;
  Linear correlation_embedder_;
  std::vector<float> correlation_scale_;
  std::vector<CorrelationTarget> targets_;  // the goal maps of the correlation stages, per encode()
  FloatBuffer correlation_feature_, correlation_out_;
};

}  // namespace t2a::nn

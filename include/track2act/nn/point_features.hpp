// Per-point image features, this library's extension of the small track models (metadata point_features; the
// released architecture has none). The encoder's maps of the start and the goal image at the named stages are
// sampled bilinearly at every query point, concatenated [start stages..., goal stages...] and projected by
// `point_embedder` (Linear 2F -> D) onto that point's DiT token, so a token sees the image where its point lies
// instead of only the global image code. The sampling is torch's grid_sample(mode bilinear, padding_mode border,
// align_corners False): pixel x of an S-px image maps to map column x * w / S - 0.5, clamped to the map.
//
// Correlation (metadata correlation, the same kind of extension): for each named stage, the start map sampled at the
// query point is compared with every cell of the goal map, both centred on the goal map's mean and normalised
// (cosine similarity), times a learned scale; the softmax over the cells says where the point's look went in the goal
// image, and `correlation_embedder` (Linear sum(h w) -> D) adds the stages' distributions, each times its number of
// cells (mean 1), to the point's token. This
// is the point trackers' cost volume, global because the objects move up to half the image.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/nn/gemm.hpp>

namespace t2a::nn {

// One stage's output of the encoder, channel-last (height*width, channels), row = y*width + x.
struct StageMap {
  int height = 0;
  int width = 0;
  int channels = 0;
  FloatBuffer values;

  // Copies a channel-last map in (allocates only when it grows).
  void assign(const float* x, int h, int w, int c) {
    height = h;
    width = w;
    channels = c;
    const std::size_t n = static_cast<std::size_t>(h) * static_cast<std::size_t>(w) * static_cast<std::size_t>(c);
    std::copy(x, x + n, values.reserve(n));
  }
};

// The four ResNet stages (layer1..layer4) an encoder forward can keep, as `wanted` says.
struct StageMaps {
  std::array<bool, 4> wanted{};
  std::array<StageMap, 4> maps;
};

// "layer2,layer3" -> {1, 2}; "" or "none" -> {}. FormatError naming `source` and the metadata `key` for an unknown
// or repeated stage.
inline std::vector<int> parse_point_feature_stages(const std::string& text, const std::string& source,
                                                   const std::string& key = "point_features") {
  std::vector<int> stages;
  if (text.empty() || text == "none") return stages;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    std::string name = text.substr(start, comma - start);
    name.erase(0, name.find_first_not_of(' '));
    name.erase(name.find_last_not_of(' ') + 1);
    int stage = -1;
    for (int k = 0; k < 4; ++k) {
      if (name == "layer" + std::to_string(k + 1)) stage = k;
    }
    if (stage < 0) {
      throw FormatError(source + ": metadata " + key + " names '" + name +
                        "', expected a comma list of layer1, layer2, layer3, layer4");
    }
    if (std::find(stages.begin(), stages.end(), stage) != stages.end()) {
      throw FormatError(source + ": metadata " + key + " names '" + name + "' twice");
    }
    stages.push_back(stage);
    start = comma + 1;
  }
  return stages;
}

// out (map.channels) = the map sampled at pixel (x, y) of an image_size x image_size image.
inline void sample_stage_map(const StageMap& map, float x, float y, int image_size, float* out) {
  const auto source = [image_size](float px, int n) {
    const float u = px * static_cast<float>(n) / static_cast<float>(image_size) - 0.5f;
    return std::min(std::max(u, 0.f), static_cast<float>(n - 1));
  };
  const float u = source(x, map.width);
  const float v = source(y, map.height);
  const int x0 = static_cast<int>(std::floor(u));
  const int y0 = static_cast<int>(std::floor(v));
  const int x1 = std::min(x0 + 1, map.width - 1);
  const int y1 = std::min(y0 + 1, map.height - 1);
  const float fx = u - static_cast<float>(x0);
  const float fy = v - static_cast<float>(y0);
  const std::size_t c = static_cast<std::size_t>(map.channels);
  const auto at = [&](int yy, int xx) {
    return map.values.data() +
           (static_cast<std::size_t>(yy) * static_cast<std::size_t>(map.width) + static_cast<std::size_t>(xx)) * c;
  };
  const float* a = at(y0, x0);
  const float* b = at(y0, x1);
  const float* d = at(y1, x0);
  const float* e = at(y1, x1);
  const float wa = (1.f - fx) * (1.f - fy), wb = fx * (1.f - fy), wd = (1.f - fx) * fy, we = fx * fy;
  for (std::size_t q = 0; q < c; ++q) out[q] = wa * a[q] + wb * b[q] + wd * d[q] + we * e[q];
}

// A goal map made ready for correlation: its cells minus their mean, each normalised to unit length (rows of
// `unit_cells`, cell j = y * width + x), and the mean that query features are centred on too.
struct CorrelationTarget {
  int cells = 0;
  int channels = 0;
  FloatBuffer unit_cells;  // (cells, channels)
  FloatBuffer mean;        // (channels)
};

namespace detail {
// torch's F.normalize: x / max(|x|, 1e-12).
inline void normalize_row(float* x, std::size_t n) {
  double sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) sum += static_cast<double>(x[i]) * static_cast<double>(x[i]);
  const float inv = 1.f / std::max(static_cast<float>(std::sqrt(sum)), 1e-12f);
  for (std::size_t i = 0; i < n; ++i) x[i] *= inv;
}
}  // namespace detail

// Fills `target` from the goal image's map (allocates only when it grows).
inline void prepare_correlation_target(const StageMap& goal, CorrelationTarget& target) {
  const std::size_t cells = static_cast<std::size_t>(goal.height) * static_cast<std::size_t>(goal.width);
  const std::size_t c = static_cast<std::size_t>(goal.channels);
  target.cells = static_cast<int>(cells);
  target.channels = goal.channels;
  float* mean = target.mean.reserve(c);
  float* unit = target.unit_cells.reserve(cells * c);
  std::fill(mean, mean + c, 0.f);
  for (std::size_t j = 0; j < cells; ++j) {
    for (std::size_t q = 0; q < c; ++q) mean[q] += goal.values.data()[j * c + q];
  }
  for (std::size_t q = 0; q < c; ++q) mean[q] /= static_cast<float>(cells);
  for (std::size_t j = 0; j < cells; ++j) {
    for (std::size_t q = 0; q < c; ++q) unit[j * c + q] = goal.values.data()[j * c + q] - mean[q];
    detail::normalize_row(unit + j * c, c);
  }
}

// out (target.cells) = softmax_j(scale * cos(start(x, y) - mean, goal_j - mean)): where the look of pixel (x, y) of
// the start image lies in the goal image. `feature` holds target.channels floats of scratch.
inline void correlation_distribution(const StageMap& start, const CorrelationTarget& target, float x, float y,
                                     int image_size, float scale, float* feature, float* out) {
  const std::size_t c = static_cast<std::size_t>(target.channels);
  sample_stage_map(start, x, y, image_size, feature);
  for (std::size_t q = 0; q < c; ++q) feature[q] -= target.mean.data()[q];
  detail::normalize_row(feature, c);
  float top = -std::numeric_limits<float>::infinity();
  for (int j = 0; j < target.cells; ++j) {
    const float* g = target.unit_cells.data() + static_cast<std::size_t>(j) * c;
    float dot = 0.f;
    for (std::size_t q = 0; q < c; ++q) dot += feature[q] * g[q];
    out[j] = scale * dot;
    top = std::max(top, out[j]);
  }
  float sum = 0.f;
  for (int j = 0; j < target.cells; ++j) {
    out[j] = std::exp(out[j] - top);
    sum += out[j];
  }
  for (int j = 0; j < target.cells; ++j) out[j] /= sum;
}

}  // namespace t2a::nn

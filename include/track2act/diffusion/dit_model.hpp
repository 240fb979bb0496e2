// A diffusion::ModelFn over a DiT and a fixed label embedding y: per step the condition c = t_embedder(t) + y is
// computed once and the S samples go through the network one after another (attention mixes all points of a
// sample, so samples cannot share one forward).
#pragma once

#include <track2act/diffusion/samplers.hpp>
#include <track2act/nn/dit.hpp>

#include <track2act/core/error.hpp>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace t2a::diffusion {

// `dit` must outlive the returned function; y (hidden_size) is copied, and so is `token_offset` (points x
// hidden_size, the point features' token offsets shared by every sample; null for models without them), which
// fixes the number of points the function accepts.
inline ModelFn dit_model(nn::DiT& dit, const float* y, const float* token_offset = nullptr, int offset_points = 0) {
  auto label = std::make_shared<std::vector<float>>(y, y + dit.hidden_size());
  auto c = std::make_shared<std::vector<float>>(static_cast<std::size_t>(dit.hidden_size()));
  auto offset = std::make_shared<std::vector<float>>();
  if (token_offset) {
    if (offset_points < 1) throw InvalidArgument("dit_model: a token offset needs its number of points");
    offset->assign(token_offset, token_offset + static_cast<std::size_t>(offset_points) *
                                                    static_cast<std::size_t>(dit.hidden_size()));
  }
  nn::DiT* net = &dit;
  return [net, label, c, offset, offset_points](float t, int samples, int points, const float* x, float* out) {
    if (!offset->empty() && points != offset_points) {
      throw ShapeError("dit_model: " + std::to_string(points) + " points, the token offset holds " +
                       std::to_string(offset_points));
    }
    net->condition(t, label->data(), c->data());
    const std::size_t in = static_cast<std::size_t>(net->in_channels()) * static_cast<std::size_t>(points);
    const std::size_t on = static_cast<std::size_t>(net->out_channels()) * static_cast<std::size_t>(points);
    const float* off = offset->empty() ? nullptr : offset->data();
    for (int s = 0; s < samples; ++s) {
      net->forward(x + static_cast<std::size_t>(s) * in, points, c->data(), out + static_cast<std::size_t>(s) * on,
                   nullptr, off);
    }
  };
}

}  // namespace t2a::diffusion

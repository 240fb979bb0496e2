// A diffusion::ModelFn over a DiT and a fixed label embedding y: per step the condition c = t_embedder(t) + y is
// computed once and the S samples go through the network one after another (attention mixes all points of a
// sample, so samples cannot share one forward).
#pragma once

#include <track2act/diffusion/samplers.hpp>
#include <track2act/nn/dit.hpp>

#include <cstddef>
#include <memory>
#include <vector>

namespace t2a::diffusion {

// `dit` must outlive the returned function; y (hidden_size) is copied.
inline ModelFn dit_model(nn::DiT& dit, const float* y) {
  auto label = std::make_shared<std::vector<float>>(y, y + dit.hidden_size());
  auto c = std::make_shared<std::vector<float>>(static_cast<std::size_t>(dit.hidden_size()));
  nn::DiT* net = &dit;
  return [net, label, c](float t, int samples, int points, const float* x, float* out) {
    net->condition(t, label->data(), c->data());
    const std::size_t in = static_cast<std::size_t>(net->in_channels()) * static_cast<std::size_t>(points);
    const std::size_t on = static_cast<std::size_t>(net->out_channels()) * static_cast<std::size_t>(points);
    for (int s = 0; s < samples; ++s) {
      net->forward(x + static_cast<std::size_t>(s) * in, points, c->data(), out + static_cast<std::size_t>(s) * on);
    }
  };
}

}  // namespace t2a::diffusion

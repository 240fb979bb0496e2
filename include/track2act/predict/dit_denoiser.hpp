// The DiT as the samplers' denoiser: a diffusion::ModelFn over a DiT and a fixed label embedding y. Per step the
// condition c = t_embedder(t) + y is computed once and the S samples go through the network one after another
// (attention mixes all points of a sample, so samples cannot share one forward). The samplers (diffusion/) take any
// ModelFn; this binds ours.
#pragma once

#include <track2act/diffusion/samplers.hpp>
#include <track2act/nn/dit.hpp>

#include <track2act/core/error.hpp>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace t2a::predict {

// `dit` must outlive the returned function; y (hidden_size) is copied, and so are the extensions' token inputs
// (the point offsets of `offset_points` points, which then fixes the number of points the function accepts, and
// the context tokens), shared by every sample.
inline diffusion::ModelFn dit_denoiser(nn::DiT& dit, const float* y, const nn::TokenInputs& extra = {},
                                       int offset_points = 0) {
  const std::size_t d = static_cast<std::size_t>(dit.hidden_size());
  auto label = std::make_shared<std::vector<float>>(y, y + d);
  auto c = std::make_shared<std::vector<float>>(d);
  auto offsets = std::make_shared<std::vector<float>>();
  auto context = std::make_shared<std::vector<float>>();
  if (extra.point_offsets) {
    if (offset_points < 1) throw InvalidArgument("dit_denoiser: point offsets need their number of points");
    offsets->assign(extra.point_offsets, extra.point_offsets + static_cast<std::size_t>(offset_points) * d);
  }
  if (extra.context_tokens < 0 || (extra.context_tokens > 0) != (extra.context != nullptr)) {
    throw InvalidArgument("dit_denoiser: context tokens need both their values and their count");
  }
  if (extra.context_tokens > 0) {
    context->assign(extra.context, extra.context + static_cast<std::size_t>(extra.context_tokens) * d);
  }
  const int k = extra.context_tokens;
  nn::DiT* net = &dit;
  return [net, label, c, offsets, offset_points, context, k](float t, int samples, int points, const float* x,
                                                             float* out) {
    if (!offsets->empty() && points != offset_points) {
      throw ShapeError("dit_denoiser: " + std::to_string(points) + " points, the point offsets hold " +
                       std::to_string(offset_points));
    }
    net->condition(t, label->data(), c->data());
    const std::size_t in = static_cast<std::size_t>(net->in_channels()) * static_cast<std::size_t>(points);
    const std::size_t on = static_cast<std::size_t>(net->out_channels()) * static_cast<std::size_t>(points);
    nn::TokenInputs inputs;
    inputs.point_offsets = offsets->empty() ? nullptr : offsets->data();
    inputs.context = context->empty() ? nullptr : context->data();
    inputs.context_tokens = k;
    for (int s = 0; s < samples; ++s) {
      net->forward(x + static_cast<std::size_t>(s) * in, points, c->data(), out + static_cast<std::size_t>(s) * on,
                   nullptr, inputs);
    }
  };
}

}  // namespace t2a::predict

// predict::TrackPredictor: initial and goal images of any size + query points in input pixels -> Tracks in input
// pixels, with the reference's pre- and post-processing (docs/design.md §3):
//   both images resized to 128x128 as PIL's default Image.resize (bicubic, antialiased; see resize.hpp), float
//   0..255, planar; query points scaled to the 128x128 model image (x * 128 / W, y * 128 / H) and normalised
//   with CoordinateNormalization (lo 0, hi 96, or the weights' metadata coord_lo / coord_hi); the encoder runs
//   once per prediction, the DiT once per sampling step and sample; the result is denormalised and scaled back by
//   W / 128, H / 128. Step 0 of every track is the given query point.
// Steps t >= 1 are absolute coordinates normalised like the queries (the reference), or, for weights whose metadata
// says track_steps = displacement (this library's small models, tools/train_tracks.py --targets displacement), the
// displacement from the query point in 128-px pixels divided by displacement_scale, so a static point is 0.
// Weights with point features (metadata point_features, nn/point_features.hpp) also get every query's local image
// features from the two encoded images, as token offsets, and weights with context tokens (metadata
// context_tokens) the images' cells as extra tokens (nn/track_network.hpp); both computed once per prediction.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/diffusion/samplers.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/track_network.hpp>
#include <track2act/predict/dit_denoiser.hpp>
#include <track2act/predict/resize.hpp>
#include <track2act/predict/track_consensus.hpp>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace t2a::predict {

struct PredictOptions {
  diffusion::SamplerOptions sampler;  // default: DDPM, 250 respaced steps, learned-range variance
  std::uint64_t seed = 0;             // for the seeded generator, used when `noise` is empty
  diffusion::NoiseFn noise;           // caller-supplied noise (initial + one tensor per step, per sample)
  int samples = 1;                    // samples per call, sharing the encoder; predict() returns their median
  diffusion::ProgressFn progress;     // called after every sampling step
};

// How the model's channels 2.. (steps t >= 1) encode a track; channels 0 and 1 are always the normalised queries.
struct StepEncoding {
  enum class Kind { kAbsolute, kDisplacement };
  Kind kind = Kind::kAbsolute;
  float displacement_scale = 1.0f;  // 128-px pixels per unit (kDisplacement only)

  // Channel value -> coordinate in 128-px pixels, given the query's coordinate in 128-px pixels.
  float decode(float value, float query_px, const CoordinateNormalization& norm) const {
    return kind == Kind::kAbsolute ? norm.denormalize(value) : query_px + displacement_scale * value;
  }

  void validate() const {
    if (kind == Kind::kDisplacement && !(std::isfinite(displacement_scale) && displacement_scale > 0)) {
      throw InvalidArgument("StepEncoding: displacement_scale must be finite and > 0, got " +
                            std::to_string(displacement_scale));
    }
  }

  // From safetensors metadata: track_steps = absolute (default) | displacement, displacement_scale.
  static StepEncoding from_metadata(const io::SafeTensors& file, const std::string& path) {
    StepEncoding e;
    const std::string kind = file.metadata_or("track_steps", "absolute");
    if (kind == "displacement") {
      e.kind = Kind::kDisplacement;
      try {
        e.displacement_scale = std::stof(file.metadata_or("displacement_scale", ""));
      } catch (const std::exception&) {
        throw FormatError(path + ": track_steps = displacement needs a number in metadata displacement_scale");
      }
    } else if (kind != "absolute") {
      throw FormatError(path + ": metadata track_steps is '" + kind + "', expected 'absolute' or 'displacement'");
    }
    try {
      e.validate();
    } catch (const InvalidArgument& err) {
      throw FormatError(path + ": " + err.what());
    }
    return e;
  }
};

class TrackPredictor {
 public:
  static constexpr int kModelImageSize = 128;
  static constexpr int kMaxPreparedSteps = 64;  // samplers of at most this many steps prepare their conditions

  // Loads encoder + DiT from one safetensors file (tools/convert_checkpoint.py); refuses a file without encoder.
  static TrackPredictor load(const std::string& weights_path, int num_threads = 0) {
    nn::DiTOptions o;
    o.num_threads = num_threads;
    return load(weights_path, o);
  }

  // The same on a thread pool shared with other models (the residual policy's ResidualPolicyOptions::pool).
  static TrackPredictor load(const std::string& weights_path, std::shared_ptr<ThreadPool> pool) {
    if (!pool) throw InvalidArgument("TrackPredictor::load: the thread pool is null");
    nn::DiTOptions o;
    o.pool = std::move(pool);
    return load(weights_path, o);
  }

  static TrackPredictor load(const std::string& weights_path, const nn::DiTOptions& o) {
    const auto file = io::SafeTensors::open(weights_path);
    TrackPredictor p(std::make_unique<nn::TrackNetwork>(nn::TrackNetwork::load(file, o)));
    if (!p.net_->has_encoder()) {
      throw NotFoundError(weights_path +
                          ": no 'vision_encoder.*' tensors: these are DiT-only weights, the predictor "
                          "needs the whole Track2Act network");
    }
    try {
      p.norm_.lo = std::stof(file.metadata_or("coord_lo", "0"));
      p.norm_.hi = std::stof(file.metadata_or("coord_hi", "96"));
    } catch (const std::exception&) {
      throw FormatError(weights_path + ": metadata coord_lo / coord_hi are not numbers");
    }
    p.norm_.validate();
    p.steps_ = StepEncoding::from_metadata(file, weights_path);
    return p;
  }

  explicit TrackPredictor(std::unique_ptr<nn::TrackNetwork> net, CoordinateNormalization norm = {},
                          StepEncoding steps = {})
      : net_(std::move(net)), norm_(norm), steps_(steps) {
    if (!net_) throw InvalidArgument("TrackPredictor: no network");
    norm_.validate();
    steps_.validate();
  }

  int horizon() const { return net_->dit().horizon(); }
  const CoordinateNormalization& normalization() const { return norm_; }
  const StepEncoding& step_encoding() const { return steps_; }
  nn::TrackNetwork& network() { return *net_; }
  // The pool the network runs on: give it to the residual policy (ResidualPolicyOptions::pool) to share the cores.
  std::shared_ptr<ThreadPool> thread_pool() { return net_->dit().thread_pool(); }

  // One Tracks per sample, in pixels of `initial`; `query` (P, 2) in pixels of `initial`.
  std::vector<Tracks> predict_samples(const io::Image& initial, const io::Image& goal, const Points2f& query,
                                      const PredictOptions& options = {}) {
    check_image(initial, "initial image");
    check_image(goal, "goal image");
    const int P = static_cast<int>(query.rows());
    if (P < 1) throw InvalidArgument("TrackPredictor: no query points");
    if (options.samples < 1) throw InvalidArgument("TrackPredictor: samples must be >= 1");
    const float W = static_cast<float>(initial.width), H = static_cast<float>(initial.height);
    for (int p = 0; p < P; ++p) {
      const float x = query(p, 0), y = query(p, 1);
      if (!(std::isfinite(x) && std::isfinite(y) && x >= 0 && y >= 0 && x <= W && y <= H)) {
        throw InvalidArgument("TrackPredictor: query point " + std::to_string(p) + " (" + std::to_string(x) + ", " +
                              std::to_string(y) + ") lies outside the " + std::to_string(initial.width) + "x" +
                              std::to_string(initial.height) + " image");
      }
    }
    const auto a = to_planar_float(resize_like_pil(initial, kModelImageSize, kModelImageSize));
    const auto b = to_planar_float(resize_like_pil(goal, kModelImageSize, kModelImageSize));
    nn::DiT& dit = net_->dit();
    std::vector<float> y(static_cast<std::size_t>(dit.hidden_size()));
    net_->encode(a.data(), b.data(), kModelImageSize, kModelImageSize, y.data());

    const float sx = kModelImageSize / W, sy = kModelImageSize / H;
    diffusion::SampleProblem problem;
    problem.channels = dit.in_channels();
    problem.out_channels = dit.out_channels();
    problem.samples = options.samples;
    problem.points.resize(2, P);
    for (int p = 0; p < P; ++p) {
      problem.points(0, p) = norm_.normalize(query(p, 0) * sx);
      problem.points(1, p) = norm_.normalize(query(p, 1) * sy);
    }
    const diffusion::NoiseFn noise =
        options.noise ? options.noise : diffusion::seeded_noise(options.seed, problem.channels, P);
    std::vector<float> offsets, context;
    nn::TokenInputs extra;
    if (net_->has_context_tokens()) {
      context.resize(static_cast<std::size_t>(net_->context_token_count()) *
                     static_cast<std::size_t>(dit.hidden_size()));
      net_->embed_context(context.data());
      extra.context = context.data();
      extra.context_tokens = net_->context_token_count();
    }
    if (net_->has_point_inputs()) {
      std::vector<float> query_model(2 * static_cast<std::size_t>(P));
      for (int p = 0; p < P; ++p) {
        query_model[2 * static_cast<std::size_t>(p)] = query(p, 0) * sx;
        query_model[2 * static_cast<std::size_t>(p) + 1] = query(p, 1) * sy;
      }
      offsets.resize(static_cast<std::size_t>(P) * static_cast<std::size_t>(dit.hidden_size()));
      net_->embed_points(query_model.data(), P, offsets.data());
      extra.point_offsets = offsets.data();
    }
    const auto model = dit_denoiser(dit, y.data(), extra, P);
    // The steps' conditions are known now: their adaLN modulations in one product per layer (DiT::prepare_timesteps),
    // cleared again when sampling ends, however it ends. Up to kMaxPreparedSteps steps (the stored modulations take
    // 0.6 MB per step at the released size); longer schedules compute them step by step, with the same outputs.
    const diffusion::Schedule schedule = options.sampler.schedule();
    std::vector<float> timesteps;
    if (schedule.size() <= kMaxPreparedSteps)
      timesteps.assign(schedule.timestep_map.begin(), schedule.timestep_map.end());
    dit.prepare_timesteps(timesteps.data(), static_cast<int>(timesteps.size()), y.data());
    struct ClearPrepared {
      nn::DiT& dit;
      ~ClearPrepared() { dit.prepare_timesteps(nullptr, 0, nullptr); }
    } clear_prepared{dit};
    const auto xs = diffusion::sample(model, problem, options.sampler, noise, options.progress);
    std::vector<Tracks> out;
    for (const auto& x : xs) {
      Tracks t(P, dit.horizon(), initial.size());
      for (int p = 0; p < P; ++p) {
        t.x(p, 0) = query(p, 0);
        t.y(p, 0) = query(p, 1);
        for (int s = 1; s < dit.horizon(); ++s) {
          t.x(p, s) = steps_.decode(x(2 * s, p), query(p, 0) * sx, norm_) / sx;
          t.y(p, s) = steps_.decode(x(2 * s + 1, p), query(p, 1) * sy, norm_) / sy;
        }
      }
      out.push_back(std::move(t));
    }
    return out;
  }

  // One Tracks: the sample itself, or for options.samples = K > 1 the per-coordinate median of K samples
  // (median_tracks), drawn in one batch that shares the encoder.
  Tracks predict(const io::Image& initial, const io::Image& goal, const Points2f& query,
                 const PredictOptions& options = {}) {
    return median_tracks(predict_samples(initial, goal, query, options));
  }

  // With the default 20x20 query grid of the initial image.
  Tracks predict(const io::Image& initial, const io::Image& goal, const PredictOptions& options = {}) {
    check_image(initial, "initial image");
    return predict(initial, goal, default_query_grid(initial.size(), 20), options);
  }

 private:
  static void check_image(const io::Image& im, const char* what) {
    if (im.empty() || im.width <= 0 || im.height <= 0)
      throw InvalidArgument(std::string("TrackPredictor: empty ") + what);
    if (im.channels != 3) {
      throw InvalidArgument(std::string("TrackPredictor: the ") + what + " must be RGB, it has " +
                            std::to_string(im.channels) + " channels");
    }
  }

  std::unique_ptr<nn::TrackNetwork> net_;
  CoordinateNormalization norm_;
  StepEncoding steps_;
};

}  // namespace t2a::predict

// The residual policy network (docs/design.md §4; the reference does not release one, this library defines it).
// A DiT-style transformer over P track tokens followed by h plan tokens, conditioned through adaLN on the current
// image, the goal image and the control step; the last h output tokens give h actions of 7 values (translation,
// rotation vector, gripper): residuals over the open-loop plan, or absolute actions in the "actions" mode.
//
// Tensor names (float32; tools/t2a_reference_policy.py is the PyTorch twin that writes them):
//   vision_encoder.*                  optional ResNet18-GN of the track model (same names), for I_t and G
//   track_embedder.{weight,bias}      (D, 2H), (D)   a track token: the 2H values of one track in the model layout
//                                                    (channel 2t + k), in 128x128 model pixels, normalised (lo, hi)
//   plan_embedder.{weight,bias}       (D, 10), (D)   a plan token: policy::plan_token (translation, 6D rotation,
//                                                    gripper) of the open-loop step t + k, base frame
//   plan_pos_embed                    (1, h, D)      added to the plan tokens (their order); its shape gives h
//   t_embedder.mlp.{0,2}.{weight,bias}               the DiT timestep embedder of the control step index t
//   y_embedder.{weight,bias}          (D, 2E)        on concat(emb(I_t), emb(G)), E = 512 (8 x encoder width)
//   blocks.{i}.*                                     adaLN-Zero blocks exactly as the track DiT (adaln_blocks.hpp)
//   final_layer.adaLN_modulation.1    (2D, D)        shift, scale of the final LayerNorm (on SiLU(c))
//   final_layer.fc1 (D, D), final_layer.fc2 (7, D)   the output MLP (GELU tanh between), on the last h tokens
//   point_embedder.{weight,bias} (D, 2F), (D)       only with metadata point_features (this library's extension, as
//                                                    the track model's): the current and the goal image's encoder
//                                                    maps at those stages (F channels together), sampled at each
//                                                    track's planned end (its last step), [current..., goal...],
//                                                    added to the track's token: it sees whether the object arrived
// Condition c = t_embedder(t) + y_embedder(concat(z_t, z_g)). Metadata: architecture =
// "track2act-residual-policy", num_heads, horizon (H), plan_horizon (h), mode ("residual" | "actions"),
// coord_lo, coord_hi, optional point_features ("layer2,layer3"), optional tool_frame (the gripper whose end-effector
// poses the plan tokens and the actions are: "approach_along_z 0.06", the simulated gripper, where absent; see
// core/tool_frame.hpp and robot::Corrector::tool_frame), optional camera ("fixed", where absent, or "arm": the camera
// its images came from in training; robot::Corrector::trained_on_arm_camera). Zero-initialised fc2 and adaLN layers (an
// untrained policy) return exactly zero.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/tool_frame.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/core/types.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/adaln_blocks.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/point_features.hpp>
#include <track2act/nn/resnet.hpp>
#include <track2act/nn/weights.hpp>
#include <track2act/policy/residual.hpp>

namespace t2a::policy {

struct ResidualPolicyOptions {
  int num_heads = 0;                 // 0: from the metadata 'num_heads' (an error when absent)
  bool allow_extra_tensors = false;  // ignore unknown tensors instead of refusing the file
  int num_threads = 0;               // size of the policy's own thread pool (0 = all cores), when `pool` is null
  std::shared_ptr<ThreadPool> pool;  // a pool to share with other models
  // Products of the transformer blocks and the encoder: fp32 (the reference), bf16 or automatic (see
  // nn::DiTOptions::precision); the embedders and the output MLP stay fp32.
  nn::Precision precision = nn::Precision::fp32;
};

// The size of a policy (the paper's by default), for tensor_shapes().
struct ResidualPolicyConfig {
  int hidden = 512;
  int depth = 12;
  int heads = 8;
  int horizon = 8;                // H, steps per track
  int plan_horizon = 4;           // h
  int encoder_width = 64;         // ResNet18-GN base width: image embeddings of 8 x this (512 at the torchvision width)
  bool with_encoder = false;      // list the vision_encoder.* tensors too
  std::vector<int> point_stages;  // 0-based encoder stages of the point features (empty: none), with the encoder
};

// The encoder maps of the current and the goal image that a policy with point features reads (from encode()).
struct PolicyImageMaps {
  const nn::StageMaps* current = nullptr;
  const nn::StageMaps* goal = nullptr;
};

// Intermediates of one forward, for tests (copies; the normal forward does not make them).
struct ResidualPolicyTrace {
  std::vector<float> condition;    // c (D)
  MatrixRowF point_inputs;         // (P, 2F) the sampled maps, with point features
  MatrixRowF tokens;               // (P + h, D) after the embedders
  std::vector<MatrixRowF> blocks;  // (P + h, D) after every block
};

// The simulated gripper's tool frame (examples/sim: the pinch site 6 cm along its approach axis z), which every
// policy without a tool_frame in its metadata was trained on.
inline constexpr const char* kSimulatedGripperTool = "approach_along_z 0.06";

class ResidualPolicy {
 public:
  static constexpr int kPlanTokenSize = 10;
  static constexpr int kActionSize = ActionDelta::kSize;
  static constexpr int kImageSize = 128;  // the encoder's input, as the track model's

  ResidualPolicy() = default;

  static ResidualPolicy load(const std::string& path, const ResidualPolicyOptions& options = {}) {
    const auto file = io::SafeTensors::open(path);
    return load(file, options);
  }

  // Loads every tensor (weights are copied into packed form, so `file` may go away afterwards).
  static ResidualPolicy load(const io::SafeTensors& file, const ResidualPolicyOptions& options = {}) {
    nn::WeightStore w(file);
    ResidualPolicy m;
    m.load_from(w, options);
    w.check_all_used(options.allow_extra_tensors, "the residual policy");
    return m;
  }

  // Name and shape of every tensor of a policy of this size, in a fixed order (for tools that write weights, and
  // tests and benchmarks that make them).
  static std::vector<std::pair<std::string, std::vector<std::int64_t>>> tensor_shapes(const ResidualPolicyConfig& c) {
    const std::int64_t D = c.hidden;
    std::vector<std::pair<std::string, std::vector<std::int64_t>>> t = {
        {"track_embedder.weight", {D, 2 * c.horizon}},
        {"track_embedder.bias", {D}},
        {"plan_embedder.weight", {D, kPlanTokenSize}},
        {"plan_embedder.bias", {D}},
        {"plan_pos_embed", {1, c.plan_horizon, D}},
        {"t_embedder.mlp.0.weight", {D, 256}},
        {"t_embedder.mlp.0.bias", {D}},
        {"t_embedder.mlp.2.weight", {D, D}},
        {"t_embedder.mlp.2.bias", {D}},
        {"y_embedder.weight", {D, 2 * 8 * c.encoder_width}},
        {"y_embedder.bias", {D}},
    };
    if (c.with_encoder) {
      for (auto& [name, shape] : nn::ResNet18GN::tensor_shapes(c.encoder_width))
        t.push_back({"vision_encoder." + name, shape});
    }
    if (!c.point_stages.empty()) {
      std::int64_t f = 0;
      for (const int s : c.point_stages) f += static_cast<std::int64_t>(c.encoder_width) << s;
      t.push_back({"point_embedder.weight", {D, 2 * f}});
      t.push_back({"point_embedder.bias", {D}});
    }
    for (int i = 0; i < c.depth; ++i) {
      const std::string b = "blocks." + std::to_string(i) + ".";
      for (const auto& [name, rows, cols] :
           std::vector<std::tuple<const char*, std::int64_t, std::int64_t>>{{"attn.qkv", 3 * D, D},
                                                                            {"attn.proj", D, D},
                                                                            {"mlp.fc1", 4 * D, D},
                                                                            {"mlp.fc2", D, 4 * D},
                                                                            {"adaLN_modulation.1", 6 * D, D}}) {
        t.push_back({b + name + ".weight", {rows, cols}});
        t.push_back({b + name + ".bias", {rows}});
      }
    }
    t.push_back({"final_layer.adaLN_modulation.1.weight", {2 * D, D}});
    t.push_back({"final_layer.adaLN_modulation.1.bias", {2 * D}});
    t.push_back({"final_layer.fc1.weight", {D, D}});
    t.push_back({"final_layer.fc1.bias", {D}});
    t.push_back({"final_layer.fc2.weight", {kActionSize, D}});
    t.push_back({"final_layer.fc2.bias", {kActionSize}});
    return t;
  }

  int hidden_size() const { return hidden_; }
  int depth() const { return blocks_.depth(); }
  int num_heads() const { return blocks_.num_heads(); }
  int horizon() const { return track_channels_ / 2; }  // H: steps per track
  int plan_horizon() const { return plan_h_; }         // h: plan tokens in, actions out
  ControlMode mode() const { return mode_; }
  const CoordinateNormalization& normalization() const { return norm_; }
  bool has_encoder() const { return has_encoder_; }
  // The tool frame of the gripper it was trained on (metadata tool_frame): its plan tokens and actions are that
  // gripper's end-effector poses.
  const ToolFrame& tool_frame() const { return tool_frame_; }
  // Whether its training images came from a camera riding on the arm (metadata camera "arm"; "fixed" where absent).
  bool trained_on_arm_camera() const { return arm_camera_; }
  bool has_point_features() const { return !point_stages_.empty(); }
  const std::vector<int>& point_feature_stages() const { return point_stages_; }  // 0-based: layer2 is 1
  nn::Precision precision() const { return blocks_.precision(); }
  int embedding_size() const { return embedding_; }  // of one image: z_cur and z_goal hold this many values
  const std::shared_ptr<ThreadPool>& thread_pool() const { return pool_; }

  // z (embedding_size()) = encoder(image), image (3, 128, 128) planar, values 0..255. With point features, `maps`
  // (kept by the caller, one per image) receives the encoder maps that forward() samples; it allocates only when
  // it grows.
  void encode(const float* image_chw, float* z, nn::StageMaps* maps = nullptr) {
    if (!has_encoder_) throw NotFoundError("ResidualPolicy::encode: the weights hold no 'vision_encoder' tensors");
    if (maps) {
      maps->wanted = {};
      for (const int s : point_stages_) maps->wanted[static_cast<std::size_t>(s)] = true;
    }
    encoder_.forward(image_chw, kImageSize, kImageSize, z, nullptr, maps);
  }

  // out (h, 7) row-major = policy(tracks (2H, P) normalised model layout, plan (h, 10) row-major, step, z_cur,
  // z_goal (embedding_size() each)); a policy with point features also needs both images' maps from encode().
  // Nothing is allocated after the first call at a given P.
  void forward(const float* tracks, int p, const float* plan, float step, const float* z_cur, const float* z_goal,
               float* out, ResidualPolicyTrace* trace = nullptr, const PolicyImageMaps& maps = {}) {
    if (p <= 0) throw InvalidArgument("ResidualPolicy::forward: " + std::to_string(p) + " tracks");
    if (!std::isfinite(step)) throw InvalidArgument("ResidualPolicy::forward: the control step is not finite");
    if (has_point_features() && (maps.current == nullptr || maps.goal == nullptr)) {
      throw InvalidArgument(
          "ResidualPolicy::forward: the policy has point features and needs the encoder maps of "
          "the current and the goal image (encode(image, z, &maps))");
    }
    ThreadPool* pool = pool_.get();
    const int d = hidden_;
    const int h = plan_h_;
    const int n = p + h;
    const int C = track_channels_;
    const std::size_t ds = static_cast<std::size_t>(d);
    const std::size_t ps = static_cast<std::size_t>(p);
    const std::size_t cs = static_cast<std::size_t>(C);
    float* xs = x_.reserve(static_cast<std::size_t>(n) * ds);
    float* a = a_.reserve(nn::packed_a_size(std::max(p, h), std::max({d, C, kPlanTokenSize})));
    float* tokens = tokens_.reserve(ps * cs);
    float* c = cond_.reserve(ds);
    float* sc = silu_c_.reserve(ds);
    float* mod = mod_.reserve(2 * ds);
    const std::size_t es = static_cast<std::size_t>(embedding_);
    float* z = z_.reserve(2 * es);
    float* y1 = y1_.reserve(static_cast<std::size_t>(h) * ds);

    // Condition: c = t_embedder(step) + y_embedder(concat(z_cur, z_goal)).
    std::copy(z_cur, z_cur + es, z);
    std::copy(z_goal, z_goal + es, z + es);
    float* t_emb = temb_.reserve(ds);
    embed_step(step, t_emb);
    y_embedder_.forward_vector(z, c, pool);
    for (int j = 0; j < d; ++j) c[j] += t_emb[j];

    // Track tokens (P, D) from tracks (2H, P).
    for (int ch = 0; ch < C; ++ch) {
      for (int i = 0; i < p; ++i)
        tokens[static_cast<std::size_t>(i) * cs + static_cast<std::size_t>(ch)] =
            tracks[static_cast<std::size_t>(ch) * ps + static_cast<std::size_t>(i)];
    }
    nn::pack_a(tokens, p, C, cs, a);
    nn::gemm_packed(a, p, track_embedder_.packed_weight(), nn::StoreBias{xs, ds, track_embedder_.bias()}, pool);
    if (has_point_features()) add_point_features(tracks, p, maps, xs, trace);
    // Plan tokens (h, D) after them, plus their position embedding.
    float* xp = xs + ps * ds;
    nn::pack_a(plan, h, kPlanTokenSize, kPlanTokenSize, a);
    nn::gemm_packed(a, h, plan_embedder_.packed_weight(), nn::StoreBias{xp, ds, plan_embedder_.bias()}, pool);
    for (std::size_t i = 0; i < static_cast<std::size_t>(h) * ds; ++i) xp[i] += plan_pos_embed_[i];
    if (trace) {
      trace->condition.assign(c, c + d);
      trace->tokens = Eigen::Map<const MatrixRowF>(xs, n, d);
    }

    std::copy(c, c + d, sc);
    nn::silu_inplace(sc, ds);
    blocks_.forward(xs, n, sc, pool, trace ? &trace->blocks : nullptr);

    // Output MLP on the last h tokens: fc2(GELU(fc1(modulate(norm(x), shift, scale)))).
    final_ada_.forward_vector(sc, mod, pool);
    nn::layer_norm_modulate_packed(xp, h, d, 1e-6f, mod, mod + ds, a, pool);
    nn::gemm_packed(a, h, final_fc1_.packed_weight(), nn::StoreBias{y1, ds, final_fc1_.bias()}, pool);
    nn::gelu_tanh_inplace(y1, static_cast<std::size_t>(h) * ds);
    final_fc2_.forward(y1, h, out, a, pool);
  }

  // Floating-point operations of one forward at P tracks (multiply-adds count 2), encoder not included.
  double flops(int p) const {
    const double D = hidden_;
    return blocks_.flops(p + plan_h_) + 2.0 * p * track_channels_ * D + 2.0 * plan_h_ * kPlanTokenSize * D +
           2.0 * D * (1024 + 256 + D + 2 * D) + 2.0 * plan_h_ * D * (D + kActionSize) +
           (has_point_features() ? 2.0 * p * point_embedder_.in_features() * D : 0.0);
  }

 private:
  // Track tokens += point_embedder([current maps, goal maps] sampled at each track's last step, in 128-px pixels).
  void add_point_features(const float* tracks, int p, const PolicyImageMaps& maps, float* xs,
                          ResidualPolicyTrace* trace) {
    for (const nn::StageMaps* image : {maps.current, maps.goal}) {
      for (const int s : point_stages_) {
        const nn::StageMap& m = image->maps[static_cast<std::size_t>(s)];
        if (!image->wanted[static_cast<std::size_t>(s)] || m.channels != (encoder_.width() << s) || m.height < 1) {
          throw InvalidArgument("ResidualPolicy::forward: the maps lack stage layer" + std::to_string(s + 1) +
                                " (fill them with this policy's encode())");
        }
      }
    }
    const std::size_t ps = static_cast<std::size_t>(p);
    const std::size_t f = static_cast<std::size_t>(point_embedder_.in_features());
    const std::size_t ds = static_cast<std::size_t>(hidden_);
    const float* end_x = tracks + static_cast<std::size_t>(track_channels_ - 2) * ps;
    const float* end_y = tracks + static_cast<std::size_t>(track_channels_ - 1) * ps;
    const float span = 0.5f * (norm_.hi - norm_.lo);
    float* in = point_inputs_.reserve(ps * f);
    for (std::size_t i = 0; i < ps; ++i) {
      const float x = (end_x[i] + 1.f) * span + norm_.lo;
      const float y = (end_y[i] + 1.f) * span + norm_.lo;
      float* row = in + i * f;
      for (const nn::StageMaps* image : {maps.current, maps.goal}) {
        for (const int s : point_stages_) {
          const nn::StageMap& m = image->maps[static_cast<std::size_t>(s)];
          nn::sample_stage_map(m, x, y, kImageSize, row);
          row += m.channels;
        }
      }
    }
    if (trace) trace->point_inputs = Eigen::Map<const MatrixRowF>(in, p, static_cast<Eigen::Index>(f));
    float* offset = point_out_.reserve(ps * ds);
    float* scratch = point_scratch_.reserve(nn::packed_a_size(p, static_cast<int>(f)));
    point_embedder_.forward(in, p, offset, scratch, pool_.get());
    for (std::size_t i = 0; i < ps * ds; ++i) xs[i] += offset[i];
  }

  // Metadata point_features -> the stages to sample and `point_embedder` (D, 2F), F = their channels.
  void load_point_features(nn::WeightStore& w) {
    const std::string& src = w.file().source();
    point_stages_ = nn::parse_point_feature_stages(w.file().metadata_or("point_features", ""), src);
    if (point_stages_.empty()) {
      if (w.contains("point_embedder.weight")) {
        throw FormatError(src +
                          ": tensor 'point_embedder.weight' but no metadata point_features naming the encoder "
                          "stages it projects");
      }
      return;
    }
    if (!has_encoder_) throw FormatError(src + ": metadata point_features needs the 'vision_encoder' tensors");
    int f = 0;
    for (const int s : point_stages_) f += encoder_.width() << s;  // layer k has width * 2^(k-1) channels
    point_embedder_.load(w, "point_embedder", 2 * f, hidden_);
  }

  void load_from(nn::WeightStore& w, const ResidualPolicyOptions& options) {
    const std::string& src = w.file().source();
    const std::string arch = w.file().metadata_or("architecture", "track2act-residual-policy");
    if (arch != "track2act-residual-policy") {
      throw FormatError(src + ": metadata architecture is '" + arch + "', not 'track2act-residual-policy'");
    }
    const auto& te = w.shape("track_embedder.weight");
    if (te.size() != 2 || te[1] < 2 || te[1] % 2 != 0) {
      throw ShapeError(src + ": tensor 'track_embedder.weight' has shape " + io::shape_string(te) +
                       ", expected (D, 2H)");
    }
    hidden_ = static_cast<int>(te[0]);
    track_channels_ = static_cast<int>(te[1]);
    const auto& pe = w.shape("plan_pos_embed");
    if (pe.size() != 3 || pe[0] != 1 || pe[1] < 1 || pe[2] != hidden_) {
      throw ShapeError(src + ": tensor 'plan_pos_embed' has shape " + io::shape_string(pe) + ", expected (1, h, " +
                       std::to_string(hidden_) + ")");
    }
    plan_h_ = static_cast<int>(pe[1]);
    const int heads = options.num_heads > 0 ? options.num_heads : nn::metadata_positive_int(w.file(), "num_heads", 0);
    if (heads <= 0) {
      throw InvalidArgument(src + ": the head count is neither in the metadata ('num_heads') nor given in the options");
    }
    const std::string mode = w.file().metadata_or("mode", "residual");
    if (mode != "residual" && mode != "actions") {
      throw FormatError(src + ": metadata mode is '" + mode + "', expected 'residual' or 'actions'");
    }
    mode_ = mode == "residual" ? ControlMode::kResidual : ControlMode::kActions;
    try {
      norm_.lo = std::stof(w.file().metadata_or("coord_lo", "0"));
      norm_.hi = std::stof(w.file().metadata_or("coord_hi", "96"));
    } catch (const std::exception&) {
      throw FormatError(src + ": metadata coord_lo / coord_hi are not numbers");
    }
    norm_.validate();
    try {
      tool_frame_ = parse_tool_frame(w.file().metadata_or("tool_frame", kSimulatedGripperTool));
    } catch (const InvalidArgument& e) {
      throw FormatError(src + ": metadata tool_frame: " + e.what());
    }
    const std::string camera = w.file().metadata_or("camera", "fixed");
    if (camera != "fixed" && camera != "arm") {
      throw FormatError(src + ": metadata camera is '" + camera + "', expected 'fixed' or 'arm'");
    }
    arm_camera_ = camera == "arm";
    const auto& f0 = w.shape("t_embedder.mlp.0.weight");
    freq_dim_ = static_cast<int>(f0.at(1));
    if (freq_dim_ % 2 != 0) throw ShapeError(src + ": odd frequency embedding size");

    track_embedder_.load(w, "track_embedder", track_channels_, hidden_);
    plan_embedder_.load(w, "plan_embedder", kPlanTokenSize, hidden_);
    plan_pos_embed_ = w.take("plan_pos_embed", {1, plan_h_, hidden_});
    t_mlp0_.load(w, "t_embedder.mlp.0", freq_dim_, hidden_);
    t_mlp2_.load(w, "t_embedder.mlp.2", hidden_, hidden_);
    const auto& ye = w.shape("y_embedder.weight");
    if (ye.size() != 2 || ye[1] <= 0 || ye[1] % 2 != 0) {
      throw ShapeError(src + ": tensor 'y_embedder.weight' has shape " + io::shape_string(ye) + ", expected (D, 2E)");
    }
    embedding_ = static_cast<int>(ye[1] / 2);
    y_embedder_.load(w, "y_embedder", 2 * embedding_, hidden_);
    blocks_.load_from(w, "blocks.", hidden_, heads);
    final_ada_.load(w, "final_layer.adaLN_modulation.1", hidden_, 2 * hidden_);
    final_fc1_.load(w, "final_layer.fc1", hidden_, hidden_);
    final_fc2_.load(w, "final_layer.fc2", hidden_, kActionSize);
    pool_ = options.pool ? options.pool : std::make_shared<ThreadPool>(options.num_threads);
    has_encoder_ = w.contains("vision_encoder.conv1.weight");
    if (has_encoder_) {
      encoder_.load_from(w, "vision_encoder.");
      encoder_.set_thread_pool(pool_);
      if (encoder_.embedding_size() != embedding_) {
        throw ShapeError(src + ": y_embedder takes 2 x " + std::to_string(embedding_) + " values, the encoder gives " +
                         std::to_string(encoder_.embedding_size()) + " per image");
      }
      encoder_.set_precision(options.precision);
    }
    load_point_features(w);
    blocks_.set_precision(options.precision);
  }

  void embed_step(float step, float* t_emb) {
    float* freq = freq_.reserve(static_cast<std::size_t>(freq_dim_));
    float* hid = temb_hidden_.reserve(static_cast<std::size_t>(hidden_));
    nn::timestep_frequency_embedding(step, freq_dim_, freq);
    t_mlp0_.forward_vector(freq, hid, pool_.get());
    nn::silu_inplace(hid, static_cast<std::size_t>(hidden_));
    t_mlp2_.forward_vector(hid, t_emb, pool_.get());
  }

  int hidden_ = 0;
  int track_channels_ = 0;  // 2H
  int plan_h_ = 0;
  int freq_dim_ = 256;
  int embedding_ = 512;
  ControlMode mode_ = ControlMode::kResidual;
  CoordinateNormalization norm_;
  ToolFrame tool_frame_;
  bool arm_camera_ = false;
  bool has_encoder_ = false;
  nn::ResNet18GN encoder_;
  std::vector<int> point_stages_;
  nn::Linear point_embedder_;
  nn::Linear track_embedder_, plan_embedder_, t_mlp0_, t_mlp2_, y_embedder_, final_ada_, final_fc1_, final_fc2_;
  std::vector<float> plan_pos_embed_;
  nn::AdaLnBlocks blocks_;
  std::shared_ptr<ThreadPool> pool_;
  // Workspace, sized on the first forward.
  nn::FloatBuffer x_, a_, tokens_, cond_, silu_c_, mod_, z_, y1_, temb_, freq_, temb_hidden_;
  nn::FloatBuffer point_inputs_, point_out_, point_scratch_;
};

}  // namespace t2a::policy

// The image encoder of Track2Act: torchvision's ResNet18 without fc, every BatchNorm2d replaced by
// GroupNorm(C/16 groups, C channels, eps 1e-5, affine) under the same names (docs/design.md §3):
//   PREFIX conv1, bn1, layer{1..4}.{0,1}.{conv1,bn1,conv2,bn2}, layer{2,3,4}.0.downsample.{0,1}
// Input: one RGB image (3, H, W) planar, float values 0..255 (no mean/std normalisation; 128x128 for Track2Act).
// Output: the 512-d embedding after global average pooling. Activations are channel-last inside.
// Pool grid g > 1 (this library's small models; metadata encoder_pool_grid): the last map is average-pooled to g x g
// cells (torch's adaptive_avg_pool2d) and flattened channel-major, an embedding of 8 * width * g * g values that
// keeps where things are in the image.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/types.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/point_features.hpp>
#include <track2act/nn/weights.hpp>

namespace t2a::nn {

// ResNet BasicBlock: relu(bn2(conv2(relu(bn1(conv1(x))))) + downsample(x)).
class BasicBlock {
 public:
  void load(WeightStore& w, const std::string& prefix, int in_channels, int out_channels, int stride) {
    in_ = in_channels;
    out_ = out_channels;
    conv1_.load(w, prefix + ".conv1", {in_channels, out_channels, 3, stride, 1});
    bn1_.load(w, prefix + ".bn1", out_channels / 16, out_channels);
    conv2_.load(w, prefix + ".conv2", {out_channels, out_channels, 3, 1, 1});
    bn2_.load(w, prefix + ".bn2", out_channels / 16, out_channels);
    has_downsample_ = stride != 1 || in_channels != out_channels;
    if (has_downsample_) {
      down_conv_.load(w, prefix + ".downsample.0", {in_channels, out_channels, 1, stride, 0});
      down_gn_.load(w, prefix + ".downsample.1", out_channels / 16, out_channels);
    }
  }
  int out_size(int in) const { return conv1_.out_size(in); }

  void set_precision(Precision p) {
    conv1_.set_precision(p);
    conv2_.set_precision(p);
    if (has_downsample_) down_conv_.set_precision(p);
  }

  // Floats of scratch for an h x w input.
  std::size_t scratch_size(int h, int w) const {
    const int ho = out_size(h);
    const int wo = out_size(w);
    const std::size_t out = static_cast<std::size_t>(ho) * wo * out_;
    std::size_t conv = std::max(conv1_.scratch_size(h, w), conv2_.scratch_size(ho, wo));
    if (has_downsample_) conv = std::max(conv, down_conv_.scratch_size(h, w));
    return 2 * out + conv + 2 * static_cast<std::size_t>(out_);
  }

  // y (Ho*Wo, out) = block(x (h*w, in)).
  void forward(const float* x, int h, int w, float* y, float* scratch, ThreadPool* pool) const {
    const int ho = out_size(h);
    const int wo = out_size(w);
    const int pixels = ho * wo;
    const std::size_t out = static_cast<std::size_t>(pixels) * static_cast<std::size_t>(out_);
    float* t = scratch;  // conv1 / bn1 output
    float* identity = scratch + out;
    float* gn = identity + out;  // 2*out_ floats
    float* conv = gn + 2 * static_cast<std::size_t>(out_);
    conv1_.forward(x, h, w, t, conv, pool);
    bn1_.forward(t, pixels, t, nullptr, true, gn, pool);
    const float* res = x;
    if (has_downsample_) {
      down_conv_.forward(x, h, w, identity, conv, pool);
      down_gn_.forward(identity, pixels, identity, nullptr, false, gn, pool);
      res = identity;
    }
    conv2_.forward(t, ho, wo, y, conv, pool);
    bn2_.forward(y, pixels, y, res, true, gn, pool);
  }

 private:
  int in_ = 0;
  int out_ = 0;
  Conv2d conv1_;
  GroupNorm bn1_;
  Conv2d conv2_;
  GroupNorm bn2_;
  bool has_downsample_ = false;
  Conv2d down_conv_;
  GroupNorm down_gn_;
};

// One image of ResNet18GN::forward_batch: (3, h, w) planar in, embedding_size() values out, and the stage maps
// to keep (null: none).
struct EncoderImage {
  const float* image_chw = nullptr;
  float* embedding = nullptr;
  StageMaps* keep = nullptr;
};

// Channel-last outputs of the stages of one forward, for tests (row = y*W + x).
struct ResNetTrace {
  MatrixRowF stem;                 // after conv1, bn1, relu, maxpool: (H/4*W/4, 64)
  std::vector<MatrixRowF> layers;  // after layer1..layer4
  std::vector<int> heights, widths;
};

class ResNet18GN {
 public:
  static constexpr int kEmbeddingSize = 512;  // at the torchvision width 64 (the released model)

  // Name and shape of every tensor (torchvision names, no prefix) at base width `width` (64 = torchvision), for
  // tools, tests and benchmarks that make weights.
  static std::vector<std::pair<std::string, std::vector<std::int64_t>>> tensor_shapes(int width = 64) {
    std::vector<std::pair<std::string, std::vector<std::int64_t>>> s;
    auto conv = [&](const std::string& n, std::int64_t cin, std::int64_t cout, std::int64_t k) {
      s.push_back({n + ".weight", {cout, cin, k, k}});
    };
    auto gn = [&](const std::string& n, std::int64_t c) {
      s.push_back({n + ".weight", {c}});
      s.push_back({n + ".bias", {c}});
    };
    conv("conv1", 3, width, 7);
    gn("bn1", width);
    const int widths[4] = {width, 2 * width, 4 * width, 8 * width};
    int in = width;
    for (int l = 0; l < 4; ++l) {
      for (int b = 0; b < 2; ++b) {
        const std::string p = "layer" + std::to_string(l + 1) + "." + std::to_string(b);
        const int cin = b == 0 ? in : widths[l];
        conv(p + ".conv1", cin, widths[l], 3);
        gn(p + ".bn1", widths[l]);
        conv(p + ".conv2", widths[l], widths[l], 3);
        gn(p + ".bn2", widths[l]);
        if (b == 0 && l > 0) {
          conv(p + ".downsample.0", cin, widths[l], 1);
          gn(p + ".downsample.1", widths[l]);
        }
      }
      in = widths[l];
    }
    return s;
  }

  // Loads `prefix` + the torchvision names; the caller checks the store for unused tensors.
  // The base width (64 in torchvision's ResNet18, narrower for small models) comes from conv1.weight.
  void load_from(WeightStore& w, const std::string& prefix) {
    const auto& c1 = w.shape(prefix + "conv1.weight");
    if (c1.size() != 4 || c1[0] <= 0 || c1[0] % 16 != 0 || c1[0] > 4096) {
      throw ShapeError(w.file().source() + ": tensor '" + prefix + "conv1.weight' has shape " + io::shape_string(c1) +
                       ", expected (W, 3, 7, 7) with W a multiple of 16 (GroupNorm uses C/16 groups)");
    }
    width_ = static_cast<int>(c1[0]);
    conv1_.load(w, prefix + "conv1", {3, width_, 7, 2, 3});
    bn1_.load(w, prefix + "bn1", width_ / 16, width_);
    const int widths[4] = {width_, 2 * width_, 4 * width_, 8 * width_};
    int in = width_;
    for (int l = 0; l < 4; ++l) {
      const std::string name = prefix + "layer" + std::to_string(l + 1);
      blocks_[2 * l].load(w, name + ".0", in, widths[l], l == 0 ? 1 : 2);
      blocks_[2 * l + 1].load(w, name + ".1", widths[l], widths[l], 1);
      in = widths[l];
    }
  }

  // Loads from a file holding only the encoder (under `prefix`), refusing other tensors unless allowed.
  static ResNet18GN load(const io::SafeTensors& file, const std::string& prefix = "", bool allow_extra = false,
                         std::shared_ptr<ThreadPool> pool = nullptr) {
    WeightStore store(file);
    ResNet18GN net;
    net.load_from(store, prefix);
    store.check_all_used(allow_extra, "the ResNet18-GN encoder");
    net.set_thread_pool(pool ? std::move(pool) : std::make_shared<ThreadPool>());
    return net;
  }

  void set_thread_pool(std::shared_ptr<ThreadPool> pool) { pool_ = std::move(pool); }
  const std::shared_ptr<ThreadPool>& thread_pool() const { return pool_; }
  int width() const { return width_; }

  // Runs every convolution at `p` (see Linear::set_precision); the GroupNorms and pools stay fp32.
  void set_precision(Precision p) {
    p = resolve_precision(p);
    conv1_.set_precision(p);
    for (auto& blk : blocks_) blk.set_precision(p);
    precision_ = p;
  }
  Precision precision() const { return precision_; }
  int pool_grid() const { return pool_grid_; }
  void set_pool_grid(int g) {
    if (g < 1 || g > 64) throw InvalidArgument("ResNet18GN: pool grid must be in 1..64, got " + std::to_string(g));
    pool_grid_ = g;
  }
  int embedding_size() const { return 8 * width_ * pool_grid_ * pool_grid_; }  // 512 at the torchvision width

  // embedding (embedding_size()) = encoder(image (3, h, w) planar, values 0..255). With `keep`, the outputs of the
  // stages it wants are copied into it (point features); nothing is allocated once its maps have their size.
  // Each layer is split over the pool.
  void forward(const float* image_chw, int h, int w, float* embedding, ResNetTrace* trace = nullptr,
               StageMaps* keep = nullptr) {
    check_image_size(h, w);
    forward_one(image_chw, h, w, embedding, trace, keep, workspace(0), pool_.get());
  }

  // Encodes `count` images of one size (each as forward()). With a pool of at least two and at most `count`
  // threads, the images run side by side, each on one thread with its layers unsplit: the small layers of this
  // network split badly (the workers wait at every layer's end), whole images do not. With more threads than
  // images they run one after another, each layer split over the pool.
  void forward_batch(const EncoderImage* images, int count, int h, int w) {
    check_image_size(h, w);
    if (count <= 0) return;
    ThreadPool* pool = pool_.get();
    const int threads = pool == nullptr ? 1 : pool->num_threads();
    if (threads < 2 || threads > count) {
      for (int i = 0; i < count; ++i) {
        const EncoderImage& im = images[i];
        forward_one(im.image_chw, h, w, im.embedding, nullptr, im.keep, workspace(0), pool);
      }
      return;
    }
    for (int t = 0; t < threads; ++t) workspace(t);  // made here, not by the workers
    pool->parallel_for(static_cast<std::size_t>(count), [&](std::size_t i, int worker) {
      const EncoderImage& im = images[i];
      forward_one(im.image_chw, h, w, im.embedding, nullptr, im.keep, workspace(worker), nullptr);
    });
  }

 private:
  // The buffers of one image's forward.
  struct Workspace {
    FloatBuffer input, act_a, act_b, scratch;
  };

  static void check_image_size(int h, int w) {
    if (h < 32 || w < 32) {
      throw InvalidArgument("ResNet18GN: image of " + std::to_string(w) + "x" + std::to_string(h) +
                            " is too small (at least 32x32)");
    }
  }

  Workspace& workspace(int worker) {
    const auto i = static_cast<std::size_t>(worker);
    if (workspaces_.size() <= i) workspaces_.resize(i + 1);
    return workspaces_[i];
  }

  void forward_one(const float* image_chw, int h, int w, float* embedding, ResNetTrace* trace, StageMaps* keep,
                   Workspace& ws, ThreadPool* pool) const {
    const int h1 = conv1_.out_size(h);
    const int w1 = conv1_.out_size(w);
    const int h2 = pool_out_size(h1, 3, 2, 1);
    const int w2 = pool_out_size(w1, 3, 2, 1);
    // Sizes of the ping-pong buffers and the scratch.
    std::size_t act = static_cast<std::size_t>(h1) * w1 * width_;
    std::size_t scratch = std::max(conv1_.scratch_size(h, w), static_cast<std::size_t>(2 * width_));
    {
      int hh = h2;
      int ww = w2;
      for (const auto& b : blocks_) {
        scratch = std::max(scratch, b.scratch_size(hh, ww));
        const int ho = b.out_size(hh);
        const int wo = b.out_size(ww);
        act = std::max(act, static_cast<std::size_t>(ho) * wo * embedding_size());
        hh = ho;
        ww = wo;
      }
    }
    float* input = ws.input.reserve(static_cast<std::size_t>(h) * w * 3);
    float* a = ws.act_a.reserve(act);
    float* b = ws.act_b.reserve(act);
    float* s = ws.scratch.reserve(scratch);
    chw_to_hwc(image_chw, 3, h, w, input);
    conv1_.forward(input, h, w, a, s, pool);
    bn1_.forward(a, h1 * w1, a, nullptr, true, s, pool);
    max_pool2d(a, h1, w1, width_, 3, 2, 1, b);
    if (trace) {
      trace->stem = Eigen::Map<const MatrixRowF>(b, h2 * w2, width_);
      trace->layers.clear();
      trace->heights.assign(1, h2);
      trace->widths.assign(1, w2);
    }
    int hh = h2;
    int ww = w2;
    int channels = width_;
    const int widths[4] = {width_, 2 * width_, 4 * width_, 8 * width_};
    for (int i = 0; i < 8; ++i) {
      const int ho = blocks_[i].out_size(hh);
      const int wo = blocks_[i].out_size(ww);
      blocks_[i].forward(b, hh, ww, a, s, pool);
      std::swap(a, b);
      hh = ho;
      ww = wo;
      channels = widths[i / 2];
      if (keep && i % 2 == 1 && keep->wanted[static_cast<std::size_t>(i / 2)]) {
        keep->maps[static_cast<std::size_t>(i / 2)].assign(b, hh, ww, channels);
      }
      if (trace && i % 2 == 1) {
        trace->layers.push_back(Eigen::Map<const MatrixRowF>(b, hh * ww, channels));
        trace->heights.push_back(hh);
        trace->widths.push_back(ww);
      }
    }
    if (pool_grid_ == 1) {
      global_avg_pool(b, hh * ww, channels, embedding);
    } else {
      adaptive_avg_pool_flat(b, hh, ww, channels, pool_grid_, embedding);
    }
  }

  int width_ = 64;
  int pool_grid_ = 1;
  Precision precision_ = Precision::fp32;
  Conv2d conv1_;
  GroupNorm bn1_;
  BasicBlock blocks_[8];
  std::shared_ptr<ThreadPool> pool_ = nullptr;
  std::vector<Workspace> workspaces_;  // one per worker of forward_batch; [0] for forward
};

}  // namespace t2a::nn

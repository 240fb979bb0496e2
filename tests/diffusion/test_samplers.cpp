// Replays whole point-conditioned runs of the small reference DiT recorded by tools/make_sampler_reference.py
// (an independent PyTorch implementation of the reference sampler) with the same noise, tensor for tensor.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <track2act/core/thread_pool.hpp>
#include <track2act/diffusion/samplers.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/predict/dit_denoiser.hpp>

namespace {

using namespace t2a::diffusion;
using t2a::MatrixRowF;

std::string data(const std::string& name) { return std::string(T2A_TEST_DATA_DIR) + "/" + name; }

struct Fixture {
  t2a::io::SafeTensors ref = t2a::io::SafeTensors::open(data("diffusion/sampler_ref.safetensors"));
  t2a::nn::DiT dit;
  std::vector<float> y;
  MatrixRowF points;  // (2, P) normalised

  explicit Fixture(int threads = 1) {
    t2a::nn::DiTOptions o;
    o.num_threads = threads;
    dit = t2a::nn::DiT::load(t2a::io::SafeTensors::open(data("nn/dit_small.safetensors")), o);
    const auto z = ref.to_float("z");
    y.resize(static_cast<std::size_t>(dit.hidden_size()));
    dit.embed_label(z.data(), y.data());
    const auto pix = ref.to_float("points");  // (P, 2)
    const int P = static_cast<int>(pix.size() / 2);
    points.resize(2, P);
    for (int p = 0; p < P; ++p) {
      for (int k = 0; k < 2; ++k) points(k, p) = 2.0f * pix[static_cast<std::size_t>(2 * p + k)] / 96.0f - 1.0f;
    }
  }
  SampleProblem problem(int samples = 1) const {
    SampleProblem pr;
    pr.channels = dit.in_channels();
    pr.out_channels = dit.out_channels();
    pr.points = points;
    pr.samples = samples;
    return pr;
  }
  NoiseFn recorded(const std::string& run, int steps) const {
    const auto init = ref.to_float(run + ".initial");
    const auto all = ref.to_float(run + ".noise");
    NoiseTensors nt;
    nt.initial.push_back(init);
    nt.steps.emplace_back();
    const std::size_t n = init.size();
    for (int k = 0; k < steps; ++k) {
      nt.steps[0].emplace_back(all.begin() + static_cast<std::ptrdiff_t>(k * n),
                               all.begin() + static_cast<std::ptrdiff_t>((k + 1) * n));
    }
    return tensor_noise(nt, dit.in_channels(), static_cast<int>(points.cols()));
  }
};

// Max difference in 128x128 model-image pixels (normalised units x (hi - lo) / 2 = 48).
double max_px(const MatrixRowF& got, const std::vector<float>& expected) {
  double m = 0;
  for (Eigen::Index i = 0; i < got.size(); ++i) {
    m = std::max(m, std::abs(static_cast<double>(got.data()[i]) - expected[static_cast<std::size_t>(i)]));
  }
  return m * 48.0;
}

void replay(const std::string& run, SamplerKind kind, int steps, double eta = 0.0, bool clip = false,
            bool lower_order_final = true) {
  Fixture f;
  SamplerOptions o;
  o.kind = kind;
  o.steps = steps;
  o.eta = eta;
  o.clip_x0 = clip;
  o.lower_order_final = lower_order_final;
  int calls = 0;
  const auto out = sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(), o, f.recorded(run, steps),
                          [&](int done, int total) {
                            ++calls;
                            EXPECT_EQ(done, calls);
                            EXPECT_EQ(total, steps);
                          });
  EXPECT_EQ(calls, steps);
  ASSERT_EQ(out.size(), 1u);
  const double px = max_px(out[0], f.ref.to_float(run + ".final"));
  const double px64 = max_px(out[0], f.ref.to_float(run + ".final64"));
  std::printf("[ replay ] %s: max |C++ - PyTorch float32| = %.5f px, vs float64 run %.5f px\n", run.c_str(), px, px64);
  EXPECT_LT(px, 0.05) << run;
  for (Eigen::Index p = 0; p < f.points.cols(); ++p) {
    EXPECT_EQ(out[0](0, p), f.points(0, p));
    EXPECT_EQ(out[0](1, p), f.points(1, p));
  }
}

TEST(Samplers, AncestralReplay10Steps) { replay("ddpm10", SamplerKind::kDDPM, 10); }
TEST(Samplers, AncestralReplay50Steps) { replay("ddpm50", SamplerKind::kDDPM, 50); }
TEST(Samplers, DdimReplay10StepsEta05) { replay("ddim10", SamplerKind::kDDIM, 10, 0.5); }
TEST(Samplers, DpmSolverPP2MReplay10Steps) { replay("dpmpp10", SamplerKind::kDPMSolverPP2M, 10); }

// With x0 clipped the random model's tracks stay within the image, so the pixel figure has a realistic scale.
TEST(Samplers, AncestralReplay50StepsClipped) { replay("ddpm50clip", SamplerKind::kDDPM, 50, 0.0, true); }
TEST(Samplers, DpmSolverPP2MReplay10StepsClipped) { replay("dpmpp10clip", SamplerKind::kDPMSolverPP2M, 10, 0.0, true); }

// Second order up to the last update (SamplerOptions::lower_order_final off), as before 2026-12-18.
TEST(Samplers, DpmSolverPP2MReplay10StepsSecondOrderToTheEnd) {
  replay("dpmpp10second", SamplerKind::kDPMSolverPP2M, 10, 0.0, false, false);
}

// The lower-order final update changes the result: both paths are live (the replays above pin each to PyTorch).
TEST(Samplers, DpmSolverPP2MLowerOrderFinalActsBelow15StepsOnly) {
  Fixture f;
  const auto px_apart = [&](int steps, const std::function<NoiseFn()>& noise) {
    SamplerOptions o;
    o.kind = SamplerKind::kDPMSolverPP2M;
    o.steps = steps;
    const auto denoiser = t2a::predict::dit_denoiser(f.dit, f.y.data());
    const MatrixRowF first = sample(denoiser, f.problem(), o, noise())[0];
    o.lower_order_final = false;
    const MatrixRowF second = sample(denoiser, f.problem(), o, noise())[0];
    return max_px(first, std::vector<float>(second.data(), second.data() + second.size()));
  };
  EXPECT_GT(px_apart(10, [&] { return f.recorded("dpmpp10", 10); }), 0.01);
  // At 15 steps and more the option does nothing.
  EXPECT_EQ(px_apart(20, [&] { return seeded_noise(3, f.dit.in_channels(), static_cast<int>(f.points.cols())); }), 0.0);
}

TEST(Samplers, SameSeedSameTracksOnAnyThreadCountAndBatched) {
  SamplerOptions o;
  o.steps = 10;
  std::vector<MatrixRowF> a, b;
  {
    Fixture f(1);
    a = sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(2), o,
               seeded_noise(7, f.dit.in_channels(), 25));
  }
  {
    Fixture f(2);
    b = sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(1), o,
               seeded_noise(7, f.dit.in_channels(), 25));
  }
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(a[0], b[0]);                                  // sample 0 alone, on 2 threads: bit for bit
  EXPECT_GT((a[0] - a[1]).cwiseAbs().maxCoeff(), 1e-3f);  // two samples differ
}

TEST(Samplers, SeededNoiseIsStandardNormal) {
  const auto gen = seeded_noise(123, 16, 625);
  std::vector<float> v(10000);
  gen(0, 3, v.data());
  double m = 0, s = 0;
  for (float x : v) m += x;
  m /= static_cast<double>(v.size());
  for (float x : v) s += (x - m) * (x - m);
  s = std::sqrt(s / static_cast<double>(v.size()));
  EXPECT_NEAR(m, 0.0, 0.05);
  EXPECT_NEAR(s, 1.0, 0.05);
  std::vector<float> w(10000);
  gen(0, 3, w.data());
  EXPECT_EQ(v, w);
  gen(1, 3, w.data());
  EXPECT_NE(v, w);
}

TEST(Samplers, MissingOrMisShapedNoiseIsAClearError) {
  Fixture f;
  SamplerOptions o;
  o.steps = 10;
  NoiseTensors nt;
  nt.initial.push_back(std::vector<float>(16 * 25));
  nt.steps.emplace_back(9, std::vector<float>(16 * 25));  // one short
  EXPECT_THROW(sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(), o, tensor_noise(nt, 16, 25)),
               t2a::NotFoundError);
  nt.steps[0].emplace_back(16 * 24);
  EXPECT_THROW(sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(), o, tensor_noise(nt, 16, 25)),
               t2a::ShapeError);
}

TEST(Samplers, FixedVariancesAndClippingRun) {
  Fixture f;
  for (auto var : {VarianceType::kFixedSmall, VarianceType::kFixedLarge}) {
    SamplerOptions o;
    o.steps = 5;
    o.variance = var;
    o.clip_x0 = true;
    const auto out = sample(t2a::predict::dit_denoiser(f.dit, f.y.data()), f.problem(), o, seeded_noise(1, 16, 25));
    EXPECT_EQ(out[0].rows(), 16);
  }
}

}  // namespace

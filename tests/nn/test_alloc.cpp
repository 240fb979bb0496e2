// A forward after the first allocates nothing: global operator new is counted around the second forward.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include <track2act/nn/dit.hpp>
#include <track2act/nn/resnet.hpp>
#include "nn_test_util.hpp"

#if defined(__GNUC__) && !defined(__clang__)
// GCC sees through the replaced operators below and mistakes free() of their malloc() for a mismatch.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, std::align_val_t al) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = static_cast<std::size_t>(al);
  if (void* p = std::aligned_alloc(a, (n + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t al) { return operator new(n, al); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n ? n : 1);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

// Both precisions; bf16 only where the processor has it.
std::vector<t2a::nn::Precision> precisions_here() {
  std::vector<t2a::nn::Precision> p{t2a::nn::Precision::fp32};
  if (t2a::nn::cpu_supports_bf16()) p.push_back(t2a::nn::Precision::bf16);
  return p;
}

TEST(NoAllocation, DiTForwardAfterTheFirstAllocatesNothing) {
  const auto weights = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small.safetensors"));
  for (const auto precision : precisions_here()) {
    t2a::nn::DiTOptions opt;
    opt.num_threads = 2;
    opt.precision = precision;
    auto model = t2a::nn::DiT::load(weights, opt);
    std::vector<float> x(16 * 25, 0.25f), y(64, 0.1f), out(32 * 25);
    model.forward(x.data(), 25, 17.f, y.data(), out.data());
    const long before = g_allocations.load();
    for (int i = 0; i < 3; ++i) model.forward(x.data(), 25, 100.f * i, y.data(), out.data());
    EXPECT_EQ(g_allocations.load() - before, 0) << t2a::nn::to_string(precision);
  }
}

TEST(NoAllocation, EncoderForwardAfterTheFirstAllocatesNothing) {
  const auto ref = t2a::io::SafeTensors::open(t2a_test::nn_data("resnet_ref.safetensors"));
  t2a::io::SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  const auto file = t2a_test::to_file(w, "resnet");
  for (const auto precision : precisions_here()) {
    auto net = t2a::nn::ResNet18GN::load(file, "", false, std::make_shared<t2a::ThreadPool>(2));
    net.set_precision(precision);
    std::vector<float> img(3 * 128 * 128, 100.f), emb(512);
    std::vector<float> batch_emb(2 * 512);
    const t2a::nn::EncoderImage batch[2] = {{img.data(), batch_emb.data()}, {img.data(), batch_emb.data() + 512}};
    net.forward(img.data(), 128, 128, emb.data());
    net.forward_batch(batch, 2, 128, 128);
    const long before = g_allocations.load();
    net.forward(img.data(), 128, 128, emb.data());
    net.forward_batch(batch, 2, 128, 128);
    EXPECT_EQ(g_allocations.load() - before, 0) << t2a::nn::to_string(precision);
  }
}

}  // namespace

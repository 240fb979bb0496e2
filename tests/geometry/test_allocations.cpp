// The RANSAC loop, the scoring, P3P and the LM refinement never allocate: counted through a replaced
// global operator new (this binary only).
#include <track2act/geometry/pnp.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "pnp_problems.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// GCC flags free() inside a replaced operator delete as a new/delete mismatch; here it is the point.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return ::operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& tag) noexcept { return ::operator new(n, tag); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

TEST(Allocations, HotLoopsDoNotAllocate) {
  std::mt19937_64 rng(41);
  const Problem p = make_problem(rng, 400, 0.5);
  const PinholeCamera cam = test_camera();
  PnpData data;
  data.resize(p.points.size());
  data.fx = cam.fx;
  data.fy = cam.fy;
  for (std::size_t i = 0; i < p.points.size(); ++i) data.set(i, p.points[i], cam.normalize(p.pixels[i]));
  AbsolutePoseEstimator estimator(data, 4.0, 2);

  long before = g_allocations.load();
  Se3d pose;
  const RansacStats stats = lo_ransac(estimator, RansacOptions(), &pose);
  EXPECT_LE(g_allocations.load() - before, 1);  // the model buffer, reserved once per call
  ASSERT_EQ(stats.status, RansacStatus::kSuccess);
  EXPECT_GT(stats.num_models, 100u);

  before = g_allocations.load();
  std::size_t inliers = 0;
  for (int k = 0; k < 10; ++k) estimator.score_model(pose, 1e300, &inliers);
  const std::size_t count = estimator.gather_inliers(pose);
  refine_pnp(estimator.inlier_data(), nullptr, count, HuberLoss(2.0), &pose);
  refine_pnp(data, estimator.inlier_indices().data(), count, CauchyLoss(2.0), &pose);
  std::vector<Se3d> poses;
  poses.reserve(4);
  const long after_reserve = g_allocations.load();
  std::array<Eigen::Vector3d, 3> x, X;
  for (int i = 0; i < 3; ++i) {
    x[i] = data.bearing(static_cast<std::size_t>(i) + 200);
    X[i] = data.point(static_cast<std::size_t>(i) + 200);
  }
  for (int k = 0; k < 10; ++k) {
    poses.clear();
    p3p(x, X, &poses);
  }
  EXPECT_EQ(g_allocations.load() - after_reserve, 0);
  EXPECT_EQ(after_reserve - before, 1);  // only the reserve above
  EXPECT_GT(inliers, 150u);
}

TEST(Allocations, CounterSeesAllocations) {  // the test above could fail
  const long before = g_allocations.load();
  std::vector<double>* v = new std::vector<double>(100);
  EXPECT_GE(g_allocations.load() - before, 2);
  delete v;
}

}  // namespace

// solve_pnp_ransac / solve_pnp on synthetic problems with known truth and on every kind of bad input.
#include <track2act/geometry/pnp.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "../test_random.hpp"
#include "pnp_problems.hpp"

namespace {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

// Oracle: LM from the true pose on the true inliers.
Se3d oracle(const Problem& p) {
  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2d> x;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    if (p.is_inlier[i]) {
      X.push_back(p.points[i]);
      x.push_back(p.pixels[i]);
    }
  }
  Se3d pose = p.truth;
  refine_pnp(X, x, test_camera(), &pose);
  return pose;
}

void expect_finite_identity_on_failure(const PnpResult& r) {
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.message.empty());
  EXPECT_TRUE(r.pose.rotation().allFinite());
  EXPECT_TRUE(r.pose.translation().allFinite());
  EXPECT_EQ(r.pose.matrix(), Eigen::Matrix4d::Identity());
  EXPECT_EQ(r.num_inliers, 0u);
  for (char c : r.inliers) EXPECT_EQ(c, 0);
}

// Fraction of correspondences whose inlier flag matches the truth.
double mask_agreement(const PnpResult& r, const Problem& p) {
  std::size_t same = 0;
  for (std::size_t i = 0; i < p.is_inlier.size(); ++i) same += (r.inliers[i] != 0) == (p.is_inlier[i] != 0);
  return static_cast<double>(same) / static_cast<double>(p.is_inlier.size());
}

class GeneralScenes : public ::testing::TestWithParam<double> {};

TEST_P(GeneralScenes, MatchesTheOracleAndFlagsTheOutliers) {
  const double outliers = GetParam();
  std::mt19937_64 rng(100 + static_cast<int>(outliers * 100));
  double err = 0.0, oracle_err = 0.0;
  const int trials = 20;
  for (int k = 0; k < trials; ++k) {
    const Problem p = make_problem(rng, 400, outliers);
    const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_GT(mask_agreement(r, p), 0.97);
    EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1.0);
    EXPECT_LT(translation_error(r.pose, p.truth), 0.01);
    EXPECT_GT(r.rms_error, 0.8);
    EXPECT_LT(r.rms_error, 2.0);
    EXPECT_EQ(r.ransac.status, RansacStatus::kSuccess);
    EXPECT_GT(r.ransac.iterations, 0u);
    err += rotation_error_deg(r.pose, p.truth);
    oracle_err += rotation_error_deg(oracle(p), p.truth);
  }
  // On average within 15% of the accuracy bound.
  EXPECT_LT(err, 1.15 * oracle_err);
}

INSTANTIATE_TEST_SUITE_P(OutlierRatios, GeneralScenes, ::testing::Values(0.0, 0.3, 0.6));

TEST(SolvePnpRansac, HighOutlierRatio) {
  std::mt19937_64 rng(7);
  const Problem p = make_problem(rng, 400, 0.8);
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1.5);
  EXPECT_GT(mask_agreement(r, p), 0.97);
  EXPECT_GT(r.ransac.iterations, 500u);  // the adaptive bound for 20% inliers
}

TEST(SolvePnpRansac, PlanarScene) {
  std::mt19937_64 rng(8);
  for (int k = 0; k < 5; ++k) {
    const Problem p = make_problem(rng, 200, 0.3, 1.0, /*planar=*/true);
    const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_LT(rotation_error_deg(r.pose, p.truth), 2.0);
    EXPECT_LT(translation_error(r.pose, p.truth), 0.02);
    EXPECT_GT(mask_agreement(r, p), 0.97);
  }
}

TEST(SolvePnpRansac, NearDegenerateThinSlabAndSmallDistantObject) {
  std::mt19937_64 rng(9);
  Problem slab = make_problem(rng, 200, 0.3, 1.0);
  for (auto& X : slab.points) X.z() = 0.9 + 0.001 * (X.z() - 0.9);  // 0.3 mm thick
  const PinholeCamera cam = test_camera();
  std::normal_distribution<double> G(0.0, 1.0);
  for (std::size_t i = 0; i < slab.points.size(); ++i) {
    if (slab.is_inlier[i]) slab.pixels[i] = cam.project<double>(slab.truth * slab.points[i]) + t2a_test::draw2(G, rng);
  }
  const PnpResult r = solve_pnp_ransac(slab.points, slab.pixels, cam);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT(rotation_error_deg(r.pose, slab.truth), 2.0);
  EXPECT_GT(mask_agreement(r, slab), 0.97);

  const Problem small = make_problem(rng, 200, 0.3, 0.3, false, /*size=*/0.05);
  const PnpResult s = solve_pnp_ransac(small.points, small.pixels, cam);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_LT(rotation_error_deg(s.pose, small.truth), 5.0);
  EXPECT_GT(mask_agreement(s, small), 0.95);
}

TEST(SolvePnpRansac, TinyProblemsAreExactWithoutNoise) {
  std::mt19937_64 rng(10);
  for (int n : {4, 5, 6, 8}) {
    for (int k = 0; k < 5; ++k) {
      const Problem p = make_problem(rng, n, 0.0, 0.0);
      const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
      ASSERT_TRUE(r.ok()) << n << ": " << r.message;
      EXPECT_EQ(r.num_inliers, static_cast<std::size_t>(n));
      EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1e-5) << n;
      EXPECT_LT(translation_error(r.pose, p.truth), 1e-7) << n;
    }
  }
}

TEST(SolvePnpRansac, TinyNoisyProblemWithOneOutlier) {
  std::mt19937_64 rng(11);
  const Problem p = make_problem(rng, 12, 1.0 / 12.0, 0.5);
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.inliers[0], 0);
  EXPECT_EQ(r.num_inliers, 11u);
  EXPECT_LT(rotation_error_deg(r.pose, p.truth), 3.0);
}

TEST(SolvePnpRansac, SameSeedSamePoseAndTheSeedIsHonoured) {
  std::mt19937_64 rng(12);
  const Problem p = make_problem(rng, 300, 0.5);
  PnpRansacOptions opt;
  const PnpResult a = solve_pnp_ransac(p.points, p.pixels, test_camera(), opt);
  const PnpResult b = solve_pnp_ransac(p.points, p.pixels, test_camera(), opt);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a.pose.matrix(), b.pose.matrix());  // bit for bit
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.ransac.iterations, b.ransac.iterations);
  std::size_t differing = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    opt.ransac.seed = seed;
    const PnpResult c = solve_pnp_ransac(p.points, p.pixels, test_camera(), opt);
    ASSERT_TRUE(c.ok());
    EXPECT_LT(rotation_error_deg(c.pose, a.pose), 0.05);
    differing += c.ransac.num_models != a.ransac.num_models;
  }
  EXPECT_GT(differing, 0u);  // other seeds draw other samples (P3P gives 1 to 4 models per sample)
}

TEST(SolvePnpRansac, FewerThanFourPoints) {
  std::mt19937_64 rng(13);
  const Problem p = make_problem(rng, 3, 0.0, 0.0);
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  EXPECT_EQ(r.status, PnpStatus::kTooFewPoints);
  expect_finite_identity_on_failure(r);
  EXPECT_NE(r.message.find("at least 4"), std::string::npos) << r.message;
  const PnpResult e = solve_pnp_ransac({}, {}, test_camera());
  EXPECT_EQ(e.status, PnpStatus::kTooFewPoints);
}

TEST(SolvePnpRansac, MismatchedSizesAndBadCameraAndBadThreshold) {
  std::mt19937_64 rng(14);
  Problem p = make_problem(rng, 20, 0.0);
  std::vector<Eigen::Vector2d> fewer(p.pixels.begin(), p.pixels.end() - 1);
  const PnpResult r = solve_pnp_ransac(p.points, fewer, test_camera());
  EXPECT_EQ(r.status, PnpStatus::kInvalidInput);
  EXPECT_NE(r.message.find("20"), std::string::npos);
  EXPECT_NE(r.message.find("19"), std::string::npos);
  const PnpResult c = solve_pnp_ransac(p.points, p.pixels, PinholeCamera(-1.0, 1.0, 0.0, 0.0));
  EXPECT_EQ(c.status, PnpStatus::kInvalidInput);
  expect_finite_identity_on_failure(c);
  PnpRansacOptions opt;
  opt.max_reprojection_error = std::nan("");
  EXPECT_EQ(solve_pnp_ransac(p.points, p.pixels, test_camera(), opt).status, PnpStatus::kInvalidInput);
}

TEST(SolvePnpRansac, NonFiniteCorrespondencesAreIgnoredAndReported) {
  std::mt19937_64 rng(15);
  Problem p = make_problem(rng, 100, 0.2);
  p.points[30].x() = std::nan("");
  p.pixels[31].y() = std::numeric_limits<double>::infinity();
  p.points[32].z() = -std::numeric_limits<double>::infinity();
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.num_ignored, 3u);
  EXPECT_NE(r.message.find("index 30"), std::string::npos) << r.message;
  EXPECT_EQ(r.inliers[30], 0);
  EXPECT_EQ(r.inliers[31], 0);
  EXPECT_EQ(r.inliers[32], 0);
  EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1.5);

  std::vector<Eigen::Vector3d> nan_points(10, Eigen::Vector3d::Constant(std::nan("")));
  std::vector<Eigen::Vector2d> pixels(10, Eigen::Vector2d(1, 2));
  const PnpResult all = solve_pnp_ransac(nan_points, pixels, test_camera());
  EXPECT_EQ(all.status, PnpStatus::kTooFewPoints);
  EXPECT_EQ(all.num_ignored, 10u);
  expect_finite_identity_on_failure(all);
}

// Mirrors points through the camera centre: the pixel stays, the point moves behind the camera.
void put_behind_camera(Problem* p, std::size_t i) {
  p->points[i] = p->truth.inverse() * Eigen::Vector3d(-(p->truth * p->points[i]));
  p->is_inlier[i] = 0;
}

TEST(SolvePnpRansac, PointsBehindTheCameraAreOutliers) {
  std::mt19937_64 rng(16);
  Problem p = make_problem(rng, 200, 0.0);
  for (std::size_t i = 0; i < 60; ++i) put_behind_camera(&p, i);
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  ASSERT_TRUE(r.ok()) << r.message;
  for (std::size_t i = 0; i < 60; ++i) EXPECT_EQ(r.inliers[i], 0) << i;
  EXPECT_EQ(r.num_inliers, 140u);
  EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1.0);
  for (std::size_t i = 60; i < 200; ++i) EXPECT_GT((r.pose * p.points[i]).z(), 0.0);

  // All behind: no rigid pose explains the mirrored cloud, though the depth-reversal (Necker) ambiguity of this
  // small, distant cube lets a part of it fit. Whatever comes back keeps its inliers in front of the camera.
  Problem behind = make_problem(rng, 100, 0.0);
  for (std::size_t i = 0; i < 100; ++i) put_behind_camera(&behind, i);
  const PnpResult b = solve_pnp_ransac(behind.points, behind.pixels, test_camera());
  if (b.ok()) {
    EXPECT_LT(b.num_inliers, 60u);
    for (std::size_t i = 0; i < 100; ++i) {
      if (b.inliers[i]) {
        EXPECT_GT((b.pose * behind.points[i]).z(), 0.0);
      }
    }
  } else {
    expect_finite_identity_on_failure(b);
  }
}

TEST(SolvePnpRansac, CollinearAndCoincidentPointsAreDegenerate) {
  std::vector<Eigen::Vector3d> line, same;
  std::vector<Eigen::Vector2d> pixels;
  for (int i = 0; i < 20; ++i) {
    line.emplace_back(0.01 * i, 0.02 * i, 1.0 + 0.005 * i);
    same.emplace_back(0.1, 0.2, 1.0);
    pixels.emplace_back(100.0 + i, 120.0 + 2 * i);
  }
  const PnpResult a = solve_pnp_ransac(line, pixels, test_camera());
  EXPECT_EQ(a.status, PnpStatus::kDegenerateGeometry);
  EXPECT_NE(a.message.find("collinear"), std::string::npos);
  expect_finite_identity_on_failure(a);
  const PnpResult b = solve_pnp_ransac(same, pixels, test_camera());
  EXPECT_EQ(b.status, PnpStatus::kDegenerateGeometry);
  EXPECT_NE(b.message.find("coincide"), std::string::npos);
  expect_finite_identity_on_failure(b);
}

TEST(SolvePnpRansac, ManyDuplicatePointsStillWork) {
  std::mt19937_64 rng(17);
  Problem p = make_problem(rng, 200, 0.2);
  for (std::size_t i = 100; i < 200; ++i) {  // half the correspondences repeat one inlier
    p.points[i] = p.points[99];
    p.pixels[i] = p.pixels[99];
  }
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT(rotation_error_deg(r.pose, p.truth), 2.0);
}

TEST(SolvePnpRansac, EverythingAnOutlierIsNoConsensus) {
  std::mt19937_64 rng(18);
  const Problem p = make_problem(rng, 300, 1.0);
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
  EXPECT_EQ(r.status, PnpStatus::kNoConsensus);
  EXPECT_NE(r.message.find("explains only"), std::string::npos) << r.message;
  expect_finite_identity_on_failure(r);
  EXPECT_EQ(r.inliers.size(), 300u);
  EXPECT_EQ(r.ransac.iterations, PnpRansacOptions().ransac.max_iterations);
  EXPECT_STREQ(to_string(r.status), "no consensus");
}

TEST(SolvePnpRansac, LossIsATemplateParameter) {
  std::mt19937_64 rng(19);
  const Problem p = make_problem(rng, 200, 0.3);
  const PnpResult h = solve_pnp_ransac<HuberLoss>(p.points, p.pixels, test_camera());
  const PnpResult c = solve_pnp_ransac<CauchyLoss>(p.points, p.pixels, test_camera());
  const PnpResult t = solve_pnp_ransac<TrivialLoss>(p.points, p.pixels, test_camera());
  ASSERT_TRUE(h.ok() && c.ok() && t.ok());
  EXPECT_LT(rotation_error_deg(h.pose, c.pose), 0.2);
  EXPECT_LT(rotation_error_deg(h.pose, t.pose), 0.2);
  EXPECT_NE(h.pose.matrix(), c.pose.matrix());
}

TEST(SolvePnp, GeneralPlanarAndTinyScenesWithoutOutliers) {
  std::mt19937_64 rng(20);
  for (bool planar : {false, true}) {
    for (int n : {4, 5, 6, 50}) {
      const Problem p = make_problem(rng, n, 0.0, 0.0, planar);
      const PnpResult r = solve_pnp(p.points, p.pixels, test_camera());
      ASSERT_TRUE(r.ok()) << r.message;
      EXPECT_LT(rotation_error_deg(r.pose, p.truth), 1e-5) << n << " planar " << planar;
      EXPECT_EQ(r.num_inliers, static_cast<std::size_t>(n));
    }
  }
  const Problem noisy = make_problem(rng, 100, 0.0, 1.0);
  const PnpResult r = solve_pnp(noisy.points, noisy.pixels, test_camera());
  ASSERT_TRUE(r.ok());
  EXPECT_LT(rotation_error_deg(r.pose, oracle(noisy)), 1e-6);  // same minimum as the oracle
}

}  // namespace

namespace noise_adaptive {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

// Squared norms of 2D Gaussian residuals (sigma per axis) kept below threshold, as the final stage sees them.
std::vector<double> truncated_squared_residuals(std::mt19937_64& rng, double sigma, double threshold, int n) {
  std::normal_distribution<double> G(0.0, sigma);
  std::vector<double> kept;
  while (static_cast<int>(kept.size()) < n) {
    const double s = t2a_test::draw2(G, rng).squaredNorm();
    if (s < threshold * threshold) kept.push_back(s);
  }
  return kept;
}

TEST(PnpNoiseEstimate, RecoversSigmaFromResidualsCutByTheThreshold) {
  std::mt19937_64 rng(41);
  // From barely cut (0.5 px under a 4 px threshold) to cut at 1.3 sigma (3 px: the plain mean would say 1.9 px).
  for (double sigma : {0.5, 1.0, 2.0, 3.0}) {
    const std::vector<double> s = truncated_squared_residuals(rng, sigma, 4.0, 4000);
    const double estimate = detail::truncated_gaussian_noise_sigma(s.data(), s.size(), 4.0);
    EXPECT_NEAR(estimate, sigma, 0.05 * sigma) << "sigma " << sigma;
  }
  // Residuals spread evenly over the disc: no Gaussian explains them, the threshold cuts the noise anywhere.
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<double> even(2000);
  for (double& s : even) s = 16.0 * U(rng);  // r^2 uniform in [0, T^2): r uniform over the disc's area
  EXPECT_TRUE(std::isinf(detail::truncated_gaussian_noise_sigma(even.data(), even.size(), 4.0)));
  EXPECT_EQ(detail::truncated_gaussian_noise_sigma(nullptr, 0, 4.0), 0.0);
  // The adapted threshold: the caller's at low noise, 3 sigma above it, at most 2.5 times the caller's.
  EXPECT_EQ(detail::noise_adapted_threshold(1.0, 4.0), 4.0);
  EXPECT_DOUBLE_EQ(detail::noise_adapted_threshold(2.0, 4.0), 6.0);
  EXPECT_EQ(detail::noise_adapted_threshold(HUGE_VAL, 4.0), 10.0);
}

// Mean rotation error over seeded problems with 3 px noise and 30 % outliers: the 4 px threshold keeps only 59 %
// of the inliers' residuals, and the kept ones are biased towards the pose that fits them.
struct NoisyRun {
  double error_deg = 0.0, oracle_deg = 0.0, noise_px = 0.0;
};
NoisyRun run_noisy(bool adapt) {
  std::mt19937_64 rng(43);
  PnpRansacOptions options;
  options.adapt_to_noise = adapt;
  NoisyRun run;
  const int trials = 30;
  for (int k = 0; k < trials; ++k) {
    const Problem p = make_problem(rng, 400, 0.3, 3.0);
    const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera(), options);
    EXPECT_TRUE(r.ok()) << r.message;
    run.error_deg += rotation_error_deg(r.pose, p.truth) / trials;
    run.oracle_deg += rotation_error_deg(oracle(p), p.truth) / trials;
    run.noise_px += r.noise_px / trials;
  }
  return run;
}

TEST(SolvePnpRansac, TheFinalStageAdaptsToThePixelNoise) {
  const NoisyRun fixed = run_noisy(false), adapted = run_noisy(true);
  EXPECT_EQ(fixed.noise_px, 0.0);            // not estimated unless asked
  EXPECT_NEAR(adapted.noise_px, 3.0, 0.45);  // from the residuals of a fitted pose: a little low
  EXPECT_LT(adapted.error_deg, 1.25 * adapted.oracle_deg);
  EXPECT_GT(fixed.error_deg, 1.4 * fixed.oracle_deg);  // what the fixed threshold costs: the test can tell
  std::printf("mean rotation error: adapted %.3f, fixed %.3f, oracle %.3f deg; noise %.2f px\n", adapted.error_deg,
              fixed.error_deg, adapted.oracle_deg, adapted.noise_px);
}

TEST(SolvePnpRansac, FewPointsKeepEveryInlierNearTheThreshold) {
  // With 12 points each one moves the fit: a pose fitted to 11 can leave the 12th just beyond 4 px although the
  // pose fitted to all 12 explains it. Counted over seeded problems without outliers.
  std::mt19937_64 rng(47);
  PnpRansacOptions without;
  without.readmit_near_threshold = false;
  int lost = 0, lost_without = 0;
  const int trials = 200;
  for (int k = 0; k < trials; ++k) {
    const Problem p = make_problem(rng, 12, 0.0);
    const PnpResult r = solve_pnp_ransac(p.points, p.pixels, test_camera());
    ASSERT_TRUE(r.ok()) << r.message;
    lost += r.num_inliers < 12;
    lost_without += solve_pnp_ransac(p.points, p.pixels, test_camera(), without).num_inliers < 12;
  }
  std::printf("problems that lost a true inlier: %d of %d (%d without the re-admission)\n", lost, trials, lost_without);
  EXPECT_LE(lost, 3);
  EXPECT_GE(lost_without, 5);
}

}  // namespace noise_adaptive

namespace sequential_test {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

TEST(SolvePnpRansac, TheSequentialTestTurnsDownWrongModelsAndKeepsThePose) {
  std::mt19937_64 rng(53);
  PnpRansacOptions off;
  off.sequential_test = false;
  std::size_t models = 0, rejected = 0;
  int same = 0;
  const int trials = 20;
  for (int k = 0; k < trials; ++k) {
    const Problem p = make_problem(rng, 400, 0.6);
    const PnpResult with = solve_pnp_ransac(p.points, p.pixels, test_camera());
    const PnpResult without = solve_pnp_ransac(p.points, p.pixels, test_camera(), off);
    ASSERT_TRUE(with.ok() && without.ok()) << with.message << without.message;
    EXPECT_LT(rotation_error_deg(with.pose, p.truth), 1.0);
    EXPECT_EQ(without.ransac.num_rejected_early, 0u);
    models += with.ransac.num_models;
    rejected += with.ransac.num_rejected_early;
    same += rotation_error_deg(with.pose, without.pose) < 1e-3;
  }
  EXPECT_GT(rejected, models / 2) << rejected << " of " << models << " models turned down early";
  EXPECT_GE(same, trials - 1);  // a wrong model can only be spared a full score, a good one is kept
  // Few correspondences: the MSAC bound is as quick, the test stays out of the way.
  const Problem small = make_problem(rng, 12, 0.25);
  EXPECT_EQ(solve_pnp_ransac(small.points, small.pixels, test_camera()).ransac.num_rejected_early, 0u);
}

}  // namespace sequential_test

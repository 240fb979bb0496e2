#include "../motion/synthetic_scene.hpp"

#include <track2act/geometry/trajectory.hpp>
#include <track2act/geometry/trajectory_smoothing.hpp>

#include <gtest/gtest.h>

#include <algorithm>

using t2a::geometry::Se3d;

namespace {

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

Se3d random_pose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 0.5);
  Eigen::Matrix<double, 6, 1> xi;
  for (int i = 0; i < 6; ++i) xi[i] = n(rng);
  return Se3d::exp(xi);
}

}  // namespace

TEST(Se3Manifold, PlusMinusAndJacobiansAgreeWithFiniteDifferences) {
  std::mt19937 rng(3);
  const t2a::geometry::Se3Manifold m;
  for (int trial = 0; trial < 5; ++trial) {
    double x[7], y[7], d[6], back[6];
    t2a::geometry::se3_to_block(random_pose(rng), x);
    std::normal_distribution<double> n(0.0, 0.3);
    for (double& v : d) v = n(rng);
    m.Plus(x, d, y);
    m.Minus(y, x, back);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(back[i], d[i], 1e-9);
    // Jacobians at delta = 0 by central differences.
    Eigen::Matrix<double, 7, 6, Eigen::RowMajor> J, Jn;
    m.PlusJacobian(x, J.data());
    for (int j = 0; j < 6; ++j) {
      double dp[6] = {0}, dm[6] = {0}, yp[7], ym[7];
      dp[j] = 1e-6, dm[j] = -1e-6;
      m.Plus(x, dp, yp);
      m.Plus(x, dm, ym);
      for (int i = 0; i < 7; ++i) Jn(i, j) = (yp[i] - ym[i]) / 2e-6;
    }
    EXPECT_LT((J - Jn).cwiseAbs().maxCoeff(), 1e-6);
    Eigen::Matrix<double, 6, 7, Eigen::RowMajor> M;
    m.MinusJacobian(x, M.data());
    EXPECT_TRUE((M * J).isIdentity(1e-9));
  }
}

TEST(Trajectory, ResamplingKeepsEndpointsAndFollowsTheGeodesic) {
  std::mt19937 rng(4);
  const Se3d a = random_pose(rng), b = random_pose(rng);
  const std::vector<Se3d> keys = {a, t2a::geometry::interpolate(a, b, 0.5), b};
  const auto out = t2a::geometry::resample_trajectory(keys, 5);
  ASSERT_EQ(out.size(), 5u);
  EXPECT_TRUE(out.front().matrix().isApprox(a.matrix(), 1e-12));
  EXPECT_TRUE(out.back().matrix().isApprox(b.matrix(), 1e-12));
  EXPECT_TRUE(out[1].matrix().isApprox(t2a::geometry::interpolate(a, b, 0.25).matrix(), 1e-9));  // one constant twist
  EXPECT_TRUE(out[2].matrix().isApprox(keys[1].matrix(), 1e-12));
  // 8 predicted steps to the robot's 50: the keyframes come back at every 7th sample.
  std::vector<Se3d> eight;
  for (int t = 0; t < 8; ++t) eight.push_back(t2a::geometry::interpolate(a, b, t / 7.0));
  const auto fifty = t2a::geometry::resample_trajectory(eight, 50);
  EXPECT_TRUE(fifty[7].matrix().isApprox(eight[1].matrix(), 1e-9));
  EXPECT_TRUE(fifty[49].matrix().isApprox(eight[7].matrix(), 1e-12));
  EXPECT_THROW(t2a::geometry::resample_trajectory({}, 5), t2a::InvalidArgument);
  EXPECT_THROW(t2a::geometry::resample_trajectory(eight, 0), t2a::InvalidArgument);
}

namespace {

struct Errors {
  double per_step_rot, per_step_trans, smooth_rot, smooth_trans, max_smooth_rot, max_smooth_trans;
};

Errors smoothing_errors(t2a::test::Motion motion, unsigned seed) {
  t2a::test::SceneOptions o;
  o.motion = motion;
  o.grid = 20;          // the pipeline's default 400 tracks
  o.track_noise = 1.5;  // noisy per-step estimates
  o.seed = seed;
  const auto scene = t2a::test::make_scene(o);
  const auto rigid = t2a::geometry::rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  EXPECT_TRUE(rigid.ok()) << rigid.message;
  const auto smooth = t2a::geometry::smooth_rigid_transforms(rigid, scene.tracks, scene.camera);
  EXPECT_TRUE(smooth.converged) << smooth.message;
  EXPECT_TRUE(smooth.poses[0].matrix().isIdentity(1e-12));
  EXPECT_LE(smooth.final_cost, smooth.initial_cost);
  std::vector<double> rp, tp, rs, ts;
  for (int t = 1; t < 8; ++t) {
    rp.push_back(t2a::test::rotation_error_deg(rigid.steps[t].T, scene.truth[t]));
    tp.push_back(t2a::test::translation_error(rigid.steps[t].T, scene.truth[t]));
    rs.push_back(t2a::test::rotation_error_deg(smooth.poses[t], scene.truth[t]));
    ts.push_back(t2a::test::translation_error(smooth.poses[t], scene.truth[t]));
  }
  return {median(rp),
          median(tp),
          median(rs),
          median(ts),
          *std::max_element(rs.begin(), rs.end()),
          *std::max_element(ts.begin(), ts.end())};
}

}  // namespace

TEST(Smoothing, LowersTheErrorOfNoisyPerStepEstimates) {
  double per_step = 0, smoothed = 0;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const Errors e = smoothing_errors(t2a::test::Motion::kDrawerPull, seed);
    per_step += e.per_step_rot + 50.0 * e.per_step_trans;  // deg + deg-equivalent of 2 cm
    smoothed += e.smooth_rot + 50.0 * e.smooth_trans;
    std::printf("seed %u: median per-step %.3f deg %.4f m, smoothed %.3f deg %.4f m\n", seed, e.per_step_rot,
                e.per_step_trans, e.smooth_rot, e.smooth_trans);
  }
  EXPECT_LT(smoothed, per_step);
}

TEST(Smoothing, DoesNotFlattenAGenuineTurn) {
  // Lift, then pour: the motion turns at the middle step. The smoothed trajectory must stay within
  // 2 deg and 2 cm of the truth at every step, the corner included.
  for (unsigned seed = 1; seed <= 2; ++seed) {
    const Errors e = smoothing_errors(t2a::test::Motion::kLiftAndPour, seed);
    EXPECT_LT(e.max_smooth_rot, 2.0) << "seed " << seed;
    EXPECT_LT(e.max_smooth_trans, 0.02) << "seed " << seed;
  }
}

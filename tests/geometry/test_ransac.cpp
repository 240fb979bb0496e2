// lo_ransac on a small 2D line estimator: the template is tested apart from PnP.
#include <track2act/geometry/ransac.hpp>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <random>

#include "../test_random.hpp"

namespace {

using namespace t2a::geometry;

// Lines n . p = d with |n| = 1.
struct Line {
  Eigen::Vector2d n = Eigen::Vector2d::UnitY();
  double d = 0.0;
};

class LineEstimator {
 public:
  using Model = Line;
  static constexpr std::size_t sample_size = 2;
  static constexpr std::size_t max_models = 1;

  LineEstimator(const std::vector<Eigen::Vector2d>& pts, double threshold) : pts_(pts), t2_(threshold * threshold) {}
  std::size_t num_data() const { return pts_.size(); }
  int generate_models(const std::uint32_t* s, std::vector<Model>* models) const {
    const Eigen::Vector2d dir = pts_[s[1]] - pts_[s[0]];
    if (dir.norm() < 1e-12) return 0;
    Line l;
    l.n = Eigen::Vector2d(-dir.y(), dir.x()).normalized();
    l.d = l.n.dot(pts_[s[0]]);
    models->push_back(l);
    return 1;
  }
  double score_model(const Model& l, double bound, std::size_t* inliers) const {
    double score = 0.0;
    *inliers = 0;
    for (const auto& p : pts_) {
      const double e = l.n.dot(p) - l.d, e2 = e * e;
      if (e2 < t2_) {
        score += e2;
        ++*inliers;
      } else {
        score += t2_;
      }
      if (score > bound) return score;
    }
    return score;
  }
  void refine_model(Model* l) {
    ++refinements;
    // Total least squares on the inliers.
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    int k = 0;
    for (const auto& p : pts_) {
      const double e = l->n.dot(p) - l->d;
      if (e * e < t2_) {
        c += p;
        ++k;
      }
    }
    if (k < 2) return;
    c /= k;
    Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
    for (const auto& p : pts_) {
      const double e = l->n.dot(p) - l->d;
      if (e * e < t2_) C += (p - c) * (p - c).transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
    l->n = es.eigenvectors().col(0);
    l->d = l->n.dot(c);
  }
  int refinements = 0;

 private:
  const std::vector<Eigen::Vector2d>& pts_;
  double t2_;
};

std::vector<Eigen::Vector2d> line_data(std::uint64_t seed, int n, double outlier_ratio) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-10.0, 10.0);
  std::normal_distribution<double> G(0.0, 0.05);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < n; ++i) {
    if (i < outlier_ratio * n) {
      pts.push_back(t2a_test::draw2(U, rng));
    } else {
      const double x = U(rng);
      pts.emplace_back(x, 0.5 * x + 1.0 + G(rng));  // y = 0.5 x + 1
    }
  }
  return pts;
}

double slope(const Line& l) { return -l.n.x() / l.n.y(); }

TEST(LoRansac, FindsTheLineAmongManyOutliers) {
  const auto pts = line_data(1, 500, 0.7);
  LineEstimator est(pts, 0.2);
  Line best;
  const RansacStats stats = lo_ransac(est, RansacOptions(), &best);
  ASSERT_EQ(stats.status, RansacStatus::kSuccess);
  EXPECT_NEAR(slope(best), 0.5, 0.01);
  EXPECT_NEAR(best.d / best.n.y(), 1.0, 0.02);
  EXPECT_GE(stats.num_inliers, 140u);
  EXPECT_LE(stats.num_inliers, 175u);  // plus outliers inside the band by chance
  EXPECT_GT(stats.num_local_optimizations, 0u);
  EXPECT_EQ(static_cast<int>(stats.num_local_optimizations), est.refinements);
  EXPECT_NEAR(stats.inlier_ratio, stats.num_inliers / 500.0, 1e-12);
}

TEST(LoRansac, AdaptiveTerminationStopsEarlyOnCleanData) {
  const auto clean = line_data(2, 500, 0.0);
  LineEstimator est(clean, 0.2);
  Line best;
  RansacOptions opt;
  opt.min_iterations = 5;
  const RansacStats stats = lo_ransac(est, opt, &best);
  EXPECT_LT(stats.iterations, 20u);
  const auto dirty = line_data(2, 500, 0.8);
  LineEstimator est2(dirty, 0.2);
  const RansacStats stats2 = lo_ransac(est2, opt, &best);
  EXPECT_GT(stats2.iterations, 100u);  // ~ log(1e-4) / log(1 - 0.2^2) = 226
  EXPECT_LT(stats2.iterations, opt.max_iterations);
}

TEST(LoRansac, SameSeedSameModel) {
  const auto pts = line_data(3, 300, 0.5);
  Line a, b, c;
  LineEstimator e1(pts, 0.2), e2(pts, 0.2), e3(pts, 0.2);
  RansacOptions opt;
  const RansacStats sa = lo_ransac(e1, opt, &a);
  const RansacStats sb = lo_ransac(e2, opt, &b);
  EXPECT_EQ(sa.iterations, sb.iterations);
  EXPECT_EQ(a.n, b.n);
  EXPECT_EQ(a.d, b.d);
  opt.seed = 12345;
  const RansacStats sc = lo_ransac(e3, opt, &c);
  EXPECT_EQ(sc.status, RansacStatus::kSuccess);
  EXPECT_NEAR(slope(c), 0.5, 0.01);
}

TEST(LoRansac, LocalOptimisationCanBeSwitchedOff) {
  const auto pts = line_data(4, 300, 0.5);
  LineEstimator est(pts, 0.2);
  Line best;
  RansacOptions opt;
  opt.local_optimization = false;
  const RansacStats stats = lo_ransac(est, opt, &best);
  EXPECT_EQ(stats.num_local_optimizations, 0u);
  EXPECT_EQ(est.refinements, 0);
  EXPECT_EQ(stats.status, RansacStatus::kSuccess);
}

TEST(LoRansac, ReportsNotEnoughDataAndNoModel) {
  const std::vector<Eigen::Vector2d> one{Eigen::Vector2d(1, 2)};
  LineEstimator est(one, 0.2);
  Line best;
  EXPECT_EQ(lo_ransac(est, RansacOptions(), &best).status, RansacStatus::kNotEnoughData);
  const std::vector<Eigen::Vector2d> same(10, Eigen::Vector2d(1, 2));  // every sample is degenerate
  LineEstimator est2(same, 0.2);
  RansacOptions opt;
  opt.max_iterations = 50;
  const RansacStats stats = lo_ransac(est2, opt, &best);
  EXPECT_EQ(stats.status, RansacStatus::kNoModel);
  EXPECT_EQ(stats.iterations, 50u);
}

TEST(LoRansac, RequiredIterationsFollowTheStandardBound) {
  EXPECT_EQ(ransac_required_iterations(0.5, 3, 0.99, 1, 100000), 35u);  // log(0.01) / log(1 - 1/8)
  EXPECT_EQ(ransac_required_iterations(1.0, 3, 0.99, 7, 100000), 7u);
  EXPECT_EQ(ransac_required_iterations(0.0, 3, 0.99, 7, 1000), 1000u);
  EXPECT_EQ(ransac_required_iterations(0.01, 3, 0.9999, 1, 1000), 1000u);
}

TEST(SplitMix64, IsDeterministicAndInRange) {
  SplitMix64 a(42), b(42);
  std::vector<int> hist(7, 0);
  for (int k = 0; k < 7000; ++k) {
    const std::uint32_t x = a.below(7);
    ASSERT_EQ(x, b.below(7));
    ASSERT_LT(x, 7u);
    ++hist[x];
  }
  for (int h : hist) EXPECT_NEAR(h, 1000, 150);
}

}  // namespace

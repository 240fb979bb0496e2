// solve_pnp_ransac(): robust absolute pose from 3D-2D correspondences (P3P in LO-RANSAC with an SPRT pre-test and
// MSAC scoring, then inlier reselection and robust LM refinement on SE(3) at a threshold that follows the pixel
// noise, and the re-admission of points near it); solve_pnp(): the same without outliers.
// Convention: pixels x ~ K (R X + t), the pose maps object/world points X into the camera frame. Eigen only.
#pragma once

#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/options.hpp>
#include <track2act/geometry/p3p.hpp>
#include <track2act/geometry/pnp_linear.hpp>
#include <track2act/geometry/pnp_refine.hpp>
#include <track2act/geometry/ransac.hpp>
#include <track2act/geometry/robust_loss.hpp>
#include <track2act/geometry/se3.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace t2a::geometry {

enum class PnpStatus {
  kSuccess,
  kInvalidInput,        // mismatched sizes, invalid camera
  kTooFewPoints,        // fewer than 4 usable correspondences
  kDegenerateGeometry,  // object points coincide or are collinear: the pose is not determined
  kNoConsensus,         // no pose is supported by enough correspondences
};

inline const char* to_string(PnpStatus status) {
  switch (status) {
    case PnpStatus::kSuccess: return "success";
    case PnpStatus::kInvalidInput: return "invalid input";
    case PnpStatus::kTooFewPoints: return "too few points";
    case PnpStatus::kDegenerateGeometry: return "degenerate geometry";
    case PnpStatus::kNoConsensus: return "no consensus";
  }
  return "unknown";
}

struct PnpResult {
  PnpStatus status = PnpStatus::kNoConsensus;
  std::string message;        // why it failed, or notes (ignored correspondences) on success
  Se3d pose;                  // identity unless status == Success; never NaN
  std::vector<char> inliers;  // (N,) 1 = inlier of the final pose, 0 = outlier or unusable input
  std::size_t num_inliers = 0;
  std::size_t num_ignored = 0;  // correspondences with non-finite coordinates, never used
  double rms_error = 0.0;       // pixels, over the final inliers
  double noise_px = 0.0;        // estimated pixel noise (sigma per axis) of the inliers; 0 unless adapt_to_noise
  RansacStats ransac;
  RefineStats refine;

  bool ok() const { return status == PnpStatus::kSuccess; }
};

// The RANSAC estimator for absolute pose (see the contract in ransac.hpp). Holds its buffers; never allocates
// after construction.
class AbsolutePoseEstimator {
 public:
  using Model = Se3d;
  static constexpr std::size_t sample_size = 3;
  static constexpr std::size_t max_models = 4;

  AbsolutePoseEstimator(const PnpData& data, double threshold_px, int lo_iterations)
      : data_(data), t2_(threshold_px * threshold_px), collect_t2_(t2_), lo_iterations_(lo_iterations) {
    const std::size_t n = data.size();
    bx_.resize(n);
    by_.resize(n);
    bz_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double inv = 1.0 / std::sqrt(data.u[i] * data.u[i] + data.v[i] * data.v[i] + 1.0);
      bx_[i] = data.u[i] * inv;
      by_[i] = data.v[i] * inv;
      bz_[i] = inv;
    }
    idx_.resize(n);
    compact_.resize(n);
    compact_.fx = data.fx;
    compact_.fy = data.fy;
  }

  std::size_t num_data() const { return data_.size(); }

  // The inlier threshold of collect_inliers() and gather_inliers() after RANSAC (which uses the one constructed).
  void set_inlier_threshold(double threshold_px) { collect_t2_ = threshold_px * threshold_px; }

  // MSAC cost of pose over all correspondences at the threshold of collect_inliers(): sum_i min(e_i^2, t^2).
  double truncated_cost(const Se3d& pose) const {
    std::size_t unused = 0;
    return msac_score(pose, std::numeric_limits<double>::infinity(), &unused, collect_t2_);
  }

  int generate_models(const std::uint32_t* sample, std::vector<Model>* models) const {
    std::array<Eigen::Vector3d, 3> x, X;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t i = sample[k];
      x[k] = Eigen::Vector3d(bx_[i], by_[i], bz_[i]);
      X[k] = data_.point(i);
    }
    return p3p(x, X, models);
  }

  double score_model(const Model& model, double bound, std::size_t* num_inliers) const {
    if (bound < std::numeric_limits<double>::infinity() && sequential_test_rejects(model)) return HUGE_VAL;
    const double score = msac_score(model, bound, num_inliers, t2_);
    if (score < bound)
      best_inlier_ratio_ = std::max(best_inlier_ratio_, static_cast<double>(*num_inliers) / num_data());
    return score;
  }

  std::size_t num_rejected_early() const { return static_cast<std::size_t>(rejected_); }

  // Wald's sequential probability ratio test before the exact score (Chum and Matas, "Optimal Randomized RANSAC",
  // 2008): a model is checked on a shuffled probe of the correspondences, 8 at a time, and rejected once the
  // likelihood ratio of "a model no better than chance" over "as good as the best so far" exceeds A. A model as
  // good as the best is rejected with probability below 1 / A (A = 1000 here, so the number of samples that
  // RANSAC's stopping rule asks for holds within 0.1 %), while a wrong one is rejected after a few dozen
  // correspondences instead of the MSAC bound's hundreds. Off until enabled; the probe is drawn from seed.
  void enable_sequential_test(std::uint64_t seed) {
    const std::size_t n = data_.size();
    std::vector<std::uint32_t> order(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
    SplitMix64 rng(seed ^ 0x5350525454455354ULL);
    for (std::size_t i = n; i > 1; --i) std::swap(order[i - 1], order[rng.below(static_cast<std::uint32_t>(i))]);
    probe_.resize(std::min<std::size_t>(n - n % 8, kProbeSize));
    for (std::size_t k = 0; k < probe_.size(); ++k)
      probe_.set(k, data_.point(order[k]), {data_.u[order[k]], data_.v[order[k]]});
    probe_.fx = data_.fx;
    probe_.fy = data_.fy;
  }

  void refine_model(Model* model) {
    const std::size_t count = gather_inliers(*model);
    if (count < 4) return;
    RefineOptions opt;
    opt.max_iterations = lo_iterations_;
    opt.initial_lambda = 1e-10;
    refine_pnp(compact_, nullptr, count, TruncatedLoss(std::sqrt(t2_)), model, opt);
  }

  // collect_inliers(), then copies those correspondences to the front of inlier_data() (contiguous, for SIMD).
  std::size_t gather_inliers(const Se3d& pose) {
    const std::size_t count = collect_inliers(pose);
    for (std::size_t k = 0; k < count; ++k) {
      const std::uint32_t i = idx_[k];
      compact_.X[k] = data_.X[i];
      compact_.Y[k] = data_.Y[i];
      compact_.Z[k] = data_.Z[i];
      compact_.u[k] = data_.u[i];
      compact_.v[k] = data_.v[i];
    }
    return count;
  }
  const PnpData& inlier_data() const { return compact_; }

  // Indices of the correspondences within the threshold of pose, into inlier_indices(); returns the count.
  std::size_t collect_inliers(const Se3d& pose) {
    const Matrix3<double>& R = pose.rotation();
    const Vector3<double>& t = pose.translation();
    std::size_t count = 0;
    const std::size_t n = data_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const double pz = R(2, 0) * data_.X[i] + R(2, 1) * data_.Y[i] + R(2, 2) * data_.Z[i] + t(2);
      const double px = R(0, 0) * data_.X[i] + R(0, 1) * data_.Y[i] + R(0, 2) * data_.Z[i] + t(0);
      const double py = R(1, 0) * data_.X[i] + R(1, 1) * data_.Y[i] + R(1, 2) * data_.Z[i] + t(1);
      const double ex = data_.fx * (px - data_.u[i] * pz), ey = data_.fy * (py - data_.v[i] * pz);
      // e^2 < t^2 z^2 without the division; z > 0 required. Written without a branch (a third to two thirds of
      // the correspondences are outliers: a branch would be mispredicted all the time).
      idx_[count] = static_cast<std::uint32_t>(i);
      count += static_cast<std::size_t>((pz > 0.0) & (ex * ex + ey * ey < collect_t2_ * pz * pz));
    }
    return count;
  }
  const std::vector<std::uint32_t>& inlier_indices() const { return idx_; }

 private:
  // Squared reprojection errors (px^2) of correspondences i..i+7 of d. Behind the camera: a huge error, so that
  // min(s, t2) charges t2 and no threshold counts it (no select(): not SIMD in Eigen 3.4).
  EIGEN_ALWAYS_INLINE static Eigen::Array<double, 8, 1> squared_errors8(const PnpData& d, std::size_t i,
                                                                        const Se3d& pose) {
    using A8 = Eigen::Array<double, 8, 1>;
    using M8 = Eigen::Map<const A8>;
    const Matrix3<double>& R = pose.rotation();
    const Vector3<double>& t = pose.translation();
    const M8 X(&d.X[i]), Y(&d.Y[i]), Z(&d.Z[i]), u(&d.u[i]), v(&d.v[i]);
    const A8 pz = R(2, 0) * X + R(2, 1) * Y + R(2, 2) * Z + t(2);
    const A8 px = R(0, 0) * X + R(0, 1) * Y + R(0, 2) * Z + t(0);
    const A8 py = R(1, 0) * X + R(1, 1) * Y + R(1, 2) * Z + t(1);
    const A8 iz = pz.max(1e-12).inverse();
    const A8 ex = d.fx * (px * iz - u), ey = d.fy * (py * iz - v);
    return ex * ex + ey * ey + (1e-9 - pz).max(0.0) * 1e30;
  }

  double msac_score(const Se3d& pose, double bound, std::size_t* num_inliers, double t2) const {
    using A8 = Eigen::Array<double, 8, 1>;
    const std::size_t n = data_.size();
    A8 acc = A8::Zero();
    A8 cnt = A8::Zero();
    double score = 0.0;
    std::size_t i = 0;
    // Blocks of 32 correspondences, 8 at a time; stop once the partial score exceeds the bound.
    while (i + 8 <= n) {
      const std::size_t block_end = std::min(n - n % 8, i + 32);
      for (; i < block_end; i += 8) {
        const A8 s = squared_errors8(data_, i, pose);
        acc += s.min(t2);
        cnt += detail::positive_indicator<8>(t2 - s);
      }
      if (detail::lane_sum(acc) > bound) return detail::lane_sum(acc);
    }
    score = detail::lane_sum(acc);
    double count = detail::lane_sum(cnt);
    for (; i < n; ++i) {
      const double s = data_.squared_error(pose, i);
      if (s < t2) {
        score += s;
        count += 1.0;
      } else {
        score += t2;
      }
    }
    *num_inliers = static_cast<std::size_t>(std::llround(count));
    return score;
  }

  static constexpr std::size_t kProbeSize = 128;
  static constexpr double kLogA = 6.907755278982137;  // log(1000)

  bool sequential_test_rejects(const Se3d& pose) const {
    if (probe_.size() == 0 || !sequential_test_applies()) return false;
    using A8 = Eigen::Array<double, 8, 1>;
    double log_lambda = 0.0, consistent = 0.0;
    for (std::size_t i = 0; i < probe_.size(); i += 8) {
      const A8 s = squared_errors8(probe_, i, pose);
      const double c = detail::lane_sum(detail::positive_indicator<8>(t2_ - s));
      consistent += c;
      log_lambda += c * log_consistent_ + (8.0 - c) * log_inconsistent_;
      if (log_lambda > kLogA) {
        // Rejected: its consistent fraction is a sample of chance's (a running mean over the rejected models).
        ++rejected_;
        chance_consistent_ += (consistent / static_cast<double>(i + 8) - chance_consistent_) / rejected_;
        return true;
      }
    }
    return false;
  }

  // Whether the test runs for the current best inlier ratio eps and chance rate delta (recomputed only when they
  // change: most models meet the same ones). Only once a best model says what "good" is, and only where it and
  // chance can be told apart. A wrong model explains almost nothing: the test rejects it after about
  // log(A) / log_inconsistent probes, the MSAC bound after the (1 - eps) n correspondences that the best model's
  // score charges in full; the test's bookkeeping costs about as much again per correspondence, so it runs where it
  // needs under a quarter as many.
  bool sequential_test_applies() const {
    const double eps = best_inlier_ratio_, delta = std::clamp(chance_consistent_, 0.01, 0.5);
    if (eps == cached_eps_ && delta == cached_delta_) return test_applies_;
    cached_eps_ = eps;
    cached_delta_ = delta;
    test_applies_ = false;
    if (!(eps > 2.0 * delta) || eps >= 1.0) return false;
    log_consistent_ = std::log(delta / eps);
    log_inconsistent_ = std::log((1.0 - delta) / (1.0 - eps));
    test_applies_ = kLogA / log_inconsistent_ <= 0.25 * (1.0 - eps) * static_cast<double>(data_.size());
    return test_applies_;
  }

  const PnpData& data_;
  double t2_;          // RANSAC's inlier threshold, squared
  double collect_t2_;  // collect_inliers()'s
  int lo_iterations_;
  std::vector<double> bx_, by_, bz_;
  std::vector<std::uint32_t> idx_;
  PnpData compact_;
  PnpData probe_;                            // shuffled correspondences of the sequential test (empty: off)
  mutable double best_inlier_ratio_ = 0;     // of the best model scored so far
  mutable double chance_consistent_ = 0.05;  // fraction of correspondences that a wrong model explains
  mutable double rejected_ = 0;
  mutable double cached_eps_ = -1, cached_delta_ = -1, log_consistent_ = 0, log_inconsistent_ = 0;
  mutable bool test_applies_ = false;
};

namespace detail {

inline bool finite_correspondence(const Eigen::Vector3d& X, const Eigen::Vector2d& x) {
  return X.allFinite() && x.allFinite();
}

// Shared input checks: fills *usable with the indices of finite correspondences, or sets status/message.
inline bool pnp_check_input(const std::vector<Eigen::Vector3d>& points3d, const std::vector<Eigen::Vector2d>& pixels,
                            const PinholeCamera& camera, PnpResult* result, std::vector<std::uint32_t>* usable) {
  result->inliers.assign(points3d.size(), 0);
  if (points3d.size() != pixels.size()) {
    result->status = PnpStatus::kInvalidInput;
    result->message =
        "points3d has " + std::to_string(points3d.size()) + " entries but pixels has " + std::to_string(pixels.size());
    result->inliers.clear();
    return false;
  }
  if (!camera.is_valid()) {
    result->status = PnpStatus::kInvalidInput;
    result->message = "camera intrinsics must be finite with fx, fy > 0";
    return false;
  }
  usable->clear();
  for (std::size_t i = 0; i < points3d.size(); ++i) {
    if (finite_correspondence(points3d[i], pixels[i])) usable->push_back(static_cast<std::uint32_t>(i));
  }
  result->num_ignored = points3d.size() - usable->size();
  if (result->num_ignored > 0) {
    result->message = "ignored " + std::to_string(result->num_ignored) +
                      " correspondences with non-finite coordinates (first at index ";
    for (std::size_t i = 0; i < points3d.size(); ++i) {
      if (!finite_correspondence(points3d[i], pixels[i])) {
        result->message += std::to_string(i) + ")";
        break;
      }
    }
  }
  if (usable->size() < 4) {
    result->status = PnpStatus::kTooFewPoints;
    const std::string note = result->message.empty() ? "" : "; " + result->message;
    result->message = "PnP needs at least 4 usable correspondences, got " + std::to_string(usable->size()) + note;
    return false;
  }
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(usable->size());
  for (std::uint32_t i : *usable) pts.push_back(points3d[i]);
  const PointCloudShape shape = point_cloud_shape(pts);
  const double extent = shape.centroid.norm() + shape.rms_radius;
  if (!(shape.rms_radius > 1e-9 * extent) || !(shape.rms_radius > 0.0)) {
    result->status = PnpStatus::kDegenerateGeometry;
    result->message = "all " + std::to_string(usable->size()) + " object points coincide";
    return false;
  }
  if (shape.thinness() < 1e-6) {
    result->status = PnpStatus::kDegenerateGeometry;
    result->message = "object points are collinear: rotation about their line is not determined";
    return false;
  }
  return true;
}

// Smallest inlier count that random pixels would reach with probability below 1% over num_tests models: each of
// the n - 3 non-sample points lands within the threshold by chance with probability p (a contrario test).
inline std::size_t min_significant_inliers(std::size_t n, double p, std::size_t num_tests) {
  if (n <= 3 || !(p > 0.0)) return 3;
  if (p >= 1.0) return n + 1;
  const double m = static_cast<double>(n - 3);
  const double log_budget = std::log(0.01 / static_cast<double>(std::max<std::size_t>(num_tests, 1)));
  // Walk up from the mean with the term ratio r_k = t(k+1)/t(k) = (m - k) / (k + 1) * p / (1 - p); beyond the
  // mean the terms fall geometrically, so P(X >= k) <= t(k) / (1 - r_k).
  std::size_t k = static_cast<std::size_t>(std::ceil(m * p));
  double kk = static_cast<double>(k);
  double log_t = kk * std::log(p) + (m - kk) * std::log1p(-p);  // + log C(m, k), without lgamma (not
  for (std::size_t j = 1; j <= k; ++j) {                        // thread-safe in glibc: it sets signgam)
    log_t += std::log((m - kk + static_cast<double>(j)) / static_cast<double>(j));
  }
  const double log_odds = std::log(p) - std::log1p(-p);
  while (k < n - 3) {
    kk = static_cast<double>(k);
    const double r = std::exp(std::log((m - kk) / (kk + 1.0)) + log_odds);
    if (r < 1.0 && log_t - std::log1p(-r) <= log_budget) break;
    log_t += std::log((m - kk) / (kk + 1.0)) + log_odds;
    ++k;
  }
  return k + 3;
}

// Probability that a uniformly random pixel in the bounding box of the pixels falls within `threshold` of a
// given projection.
inline double chance_inlier_probability(const PnpData& data, double threshold) {
  if (data.size() == 0) return 1.0;
  double u0 = data.u[0], u1 = u0, v0 = data.v[0], v1 = v0;
  for (std::size_t i = 1; i < data.size(); ++i) {
    u0 = std::min(u0, data.u[i]);
    u1 = std::max(u1, data.u[i]);
    v0 = std::min(v0, data.v[i]);
    v1 = std::max(v1, data.v[i]);
  }
  const double area = std::max((u1 - u0) * data.fx, 2.0 * threshold) * std::max((v1 - v0) * data.fy, 2.0 * threshold);
  return std::min(1.0, 3.14159265358979323846 * threshold * threshold / area);
}

// Pixel noise (sigma per axis) of the inliers of a pose: the maximum-likelihood sigma of a 2D Gaussian whose
// residual norms were kept only below `threshold` (a truncated Rayleigh distribution). squared[] holds the kept
// squared residuals (< threshold^2). With m = mean(r^2) / 2 the likelihood is stationary where
// s = m + (T^2 / 2) / (exp(T^2 / (2 s)) - 1), s = sigma^2: solved by bisection on log s. Residuals spread as if
// uniform over the disc (m >= T^2 / 4) mean that the threshold cuts the noise anywhere: the result is +inf.
inline double truncated_gaussian_noise_sigma(const double* squared, std::size_t count, double threshold) {
  if (count == 0) return 0.0;
  double m = 0.0;
  for (std::size_t k = 0; k < count; ++k) m += squared[k];
  m /= 2.0 * static_cast<double>(count);
  const double T2 = threshold * threshold;
  if (!(m > 0.0)) return 0.0;
  if (m >= 0.25 * T2) return std::numeric_limits<double>::infinity();
  auto excess = [&](double s) {  // increasing in s: < 0 below the solution, > 0 above
    const double a = 0.5 * T2 / s;
    return s - m - (a > 700.0 ? 0.0 : 0.5 * T2 / std::expm1(a));
  };
  double lo = std::log(m), hi = std::log(m) + 1.0;  // the solution is >= m
  while (excess(std::exp(hi)) < 0.0 && hi < std::log(m) + 60.0) hi += 1.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (excess(std::exp(mid)) < 0.0 ? lo : hi) = mid;
  }
  return std::sqrt(std::exp(0.5 * (lo + hi)));
}

// The final stage's threshold and loss scale follow the inliers' noise to kNoiseSigmas of it (3 sigma keeps 98.9 %
// of 2D Gaussian noise), never below the caller's threshold and never above kMaxThresholdGrowth times it (beyond,
// the noise estimate would be the outliers').
inline constexpr double kNoiseSigmas = 3.0;
inline constexpr double kMaxThresholdGrowth = 2.5;

inline double noise_adapted_threshold(double noise_px, double threshold) {
  return std::min(std::max(threshold, kNoiseSigmas * noise_px), kMaxThresholdGrowth * threshold);
}

// truncated_gaussian_noise_sigma() over the correspondences idx[0..count) of pose (squared: scratch).
inline double inlier_noise_px(const PnpData& data, const Se3d& pose, const std::vector<std::uint32_t>& idx,
                              std::size_t count, double threshold, std::vector<double>* squared) {
  squared->resize(count);
  for (std::size_t k = 0; k < count; ++k) (*squared)[k] = data.squared_error(pose, idx[k]);
  return truncated_gaussian_noise_sigma(squared->data(), count, threshold);
}

inline void pnp_fill_data(const std::vector<Eigen::Vector3d>& points3d, const std::vector<Eigen::Vector2d>& pixels,
                          const PinholeCamera& camera, const std::vector<std::uint32_t>& usable, PnpData* data) {
  data->resize(usable.size());
  data->fx = camera.fx;
  data->fy = camera.fy;
  for (std::size_t k = 0; k < usable.size(); ++k) {
    data->set(k, points3d[usable[k]], camera.normalize(pixels[usable[k]]));
  }
}

}  // namespace detail

// Robust PnP. Bad input and failure come back as a status with a message (no exceptions, never a NaN pose).
// Loss is the robust loss of the final refinement (robust_loss.hpp), constructed from options.loss_scale.
template <typename Loss = HuberLoss>
PnpResult solve_pnp_ransac(const std::vector<Eigen::Vector3d>& points3d, const std::vector<Eigen::Vector2d>& pixels,
                           const PinholeCamera& camera, const PnpRansacOptions& options = {}) {
  PnpResult result;
  std::vector<std::uint32_t> usable;
  if (!detail::pnp_check_input(points3d, pixels, camera, &result, &usable)) return result;
  if (!(options.max_reprojection_error > 0.0) || !std::isfinite(options.max_reprojection_error)) {
    result.status = PnpStatus::kInvalidInput;
    result.message = "max_reprojection_error must be a positive number of pixels";
    return result;
  }
  PnpData data;
  detail::pnp_fill_data(points3d, pixels, camera, usable, &data);
  const std::size_t n = data.size();

  AbsolutePoseEstimator estimator(data, options.max_reprojection_error, options.local_optimization_iterations);
  if (options.sequential_test) estimator.enable_sequential_test(options.ransac.seed);
  double final_threshold = options.max_reprojection_error;
  std::vector<double> squared;
  Se3d pose;
  result.ransac = lo_ransac(estimator, options.ransac, &pose);
  result.ransac.num_rejected_early = estimator.num_rejected_early();
  // At least min_num_inliers (clamped to [4, N]) and more than random pixels would explain.
  const std::size_t min_inliers = std::max<std::size_t>(
      std::max<std::size_t>(4, std::min(options.min_num_inliers, n)),
      detail::min_significant_inliers(n, detail::chance_inlier_probability(data, options.max_reprojection_error),
                                      result.ransac.num_models));
  auto fail = [&](const std::string& why) {
    result.status = PnpStatus::kNoConsensus;
    result.message = result.message.empty() ? why : why + "; " + result.message;
    result.pose = Se3d();
    std::fill(result.inliers.begin(), result.inliers.end(), 0);
    result.num_inliers = 0;
    return result;
  };
  if (result.ransac.status != RansacStatus::kSuccess) {
    return fail("no minimal sample gave a pose (degenerate correspondences)");
  }
  if (result.ransac.num_inliers < min_inliers) {
    return fail("the best pose explains only " + std::to_string(result.ransac.num_inliers) + " of " +
                std::to_string(n) + " correspondences within " + std::to_string(options.max_reprojection_error) +
                " px (need " + std::to_string(min_inliers) + "; fewer could be chance)");
  }

  // Final inlier reselection and robust refinement, at the threshold and loss scale that the inliers' pixel noise
  // asks for: a 4 px threshold keeps only 59 % of 3 px noise, so the threshold widens to 3 sigma of the noise and
  // the loss's scale grows with it, so that the refinement weighs good points as least squares would. A pass that
  // keeps the inlier count ends the passes.
  Loss loss(options.loss_scale);
  if (options.adapt_to_noise) {
    const std::size_t kept = estimator.collect_inliers(pose);
    result.noise_px =
        detail::inlier_noise_px(data, pose, estimator.inlier_indices(), kept, options.max_reprojection_error, &squared);
    final_threshold = detail::noise_adapted_threshold(result.noise_px, options.max_reprojection_error);
    loss = Loss(std::max(options.loss_scale, std::min(detail::kNoiseSigmas * result.noise_px, final_threshold)));
    estimator.set_inlier_threshold(final_threshold);
  }
  std::size_t count = estimator.gather_inliers(pose);
  for (int pass = 0; pass < options.final_refinement_passes && count >= 4; ++pass) {
    Se3d refined = pose;
    result.refine = refine_pnp(estimator.inlier_data(), nullptr, count, loss, &refined, options.refine);
    if (!refined.rotation().allFinite() || !refined.translation().allFinite()) break;
    const std::size_t new_count = estimator.gather_inliers(refined);
    if (new_count + 2 < count) {  // refinement lost the consensus: keep the RANSAC pose
      count = estimator.collect_inliers(pose);
      break;
    }
    pose = refined;
    const bool settled = new_count == count;
    count = new_count;
    if (settled) break;
  }
  // Re-admission: with few points each one moves the fit, so a point just beyond the threshold of the pose fitted
  // without it can be well within it of the pose fitted with it. Refit on the points within 1.5 thresholds and
  // keep that pose where its MSAC cost (at the final threshold) is lower.
  if (options.readmit_near_threshold && count >= 4 && options.final_refinement_passes > 0) {
    estimator.set_inlier_threshold(1.5 * final_threshold);
    const std::size_t wide = estimator.collect_inliers(pose);
    if (wide > count) {
      estimator.gather_inliers(pose);
      estimator.set_inlier_threshold(final_threshold);
      Se3d candidate = pose;
      const RefineStats stats = refine_pnp(estimator.inlier_data(), nullptr, wide, loss, &candidate, options.refine);
      if (candidate.rotation().allFinite() && candidate.translation().allFinite() &&
          estimator.truncated_cost(candidate) < estimator.truncated_cost(pose)) {
        pose = candidate;
        result.refine = stats;
      }
    }
    estimator.set_inlier_threshold(final_threshold);
    count = estimator.collect_inliers(pose);
  }
  result.ransac.refinement_cost = result.refine.final_cost;
  if (count < min_inliers || !pose.rotation().allFinite() || !pose.translation().allFinite()) {
    return fail("refinement left " + std::to_string(count) + " inliers (need " + std::to_string(min_inliers) + ")");
  }
  double sum2 = 0.0;
  for (std::size_t k = 0; k < count; ++k) {
    const std::uint32_t i = estimator.inlier_indices()[k];
    result.inliers[usable[i]] = 1;
    sum2 += data.squared_error(pose, i);
  }
  result.num_inliers = count;
  result.rms_error = std::sqrt(sum2 / static_cast<double>(count));
  result.pose = pose;
  result.status = PnpStatus::kSuccess;
  return result;
}

// Non-robust PnP for outlier-free correspondences: the linear solvers (DLT / planar), then LM with Loss on all
// points; the candidate with the lowest cost wins. Same statuses as solve_pnp_ransac.
template <typename Loss = TrivialLoss>
PnpResult solve_pnp(const std::vector<Eigen::Vector3d>& points3d, const std::vector<Eigen::Vector2d>& pixels,
                    const PinholeCamera& camera, const RefineOptions& refine_options = {}, double loss_scale = 2.0) {
  PnpResult result;
  std::vector<std::uint32_t> usable;
  if (!detail::pnp_check_input(points3d, pixels, camera, &result, &usable)) return result;
  PnpData data;
  detail::pnp_fill_data(points3d, pixels, camera, usable, &data);
  std::vector<Eigen::Vector3d> bearings(usable.size()), pts(usable.size());
  for (std::size_t k = 0; k < usable.size(); ++k) {
    bearings[k] = Eigen::Vector3d(data.u[k], data.v[k], 1.0);
    pts[k] = data.point(k);
  }
  std::vector<Se3d> candidates;
  pnp_linear(bearings, pts, &candidates);
  if (pts.size() < 6) {
    // Too few points for the DLT: P3P on the first three as well; the cost over all points decides.
    std::array<Eigen::Vector3d, 3> x{bearings[0].normalized(), bearings[1].normalized(), bearings[2].normalized()};
    std::array<Eigen::Vector3d, 3> X{pts[0], pts[1], pts[2]};
    p3p(x, X, &candidates);
  }
  const Loss loss(loss_scale);
  double best = std::numeric_limits<double>::infinity();
  for (Se3d candidate : candidates) {
    const RefineStats stats = refine_pnp(data, nullptr, data.size(), loss, &candidate, refine_options);
    if (stats.final_cost < best && candidate.rotation().allFinite() && candidate.translation().allFinite()) {
      best = stats.final_cost;
      result.pose = candidate;
      result.refine = stats;
    }
  }
  if (!(best < std::numeric_limits<double>::infinity())) {
    result.status = PnpStatus::kNoConsensus;
    result.message = "no linear solution (degenerate correspondences)";
    result.pose = Se3d();
    return result;
  }
  double sum2 = 0.0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < usable.size(); ++k) {
    const double s = data.squared_error(result.pose, k);
    if (std::isfinite(s)) {
      result.inliers[usable[k]] = 1;
      sum2 += s;
      ++count;
    }
  }
  result.num_inliers = count;
  result.rms_error = count ? std::sqrt(sum2 / static_cast<double>(count)) : 0.0;
  result.status = PnpStatus::kSuccess;
  return result;
}

}  // namespace t2a::geometry

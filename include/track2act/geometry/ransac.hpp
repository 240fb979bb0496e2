// lo_ransac<Estimator>(): LO-RANSAC with MSAC scoring, local optimisation on every new best model, adaptive
// termination from the inlier ratio and its own seeded generator (same input and seed give the same model).
// Model-agnostic; the PnP estimator and its pose convention x ~ K (R X + t) live in pnp.hpp.
#pragma once

#include <track2act/core/random.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace t2a::geometry {

// The estimator contract (what lo_ransac needs from `Estimator`):
//
//   using Model = ...;                           // copyable; e.g. Se3d
//   static constexpr std::size_t sample_size;    // minimal sample size (3 for P3P)
//   static constexpr std::size_t max_models;     // most models one minimal sample can give (4 for P3P)
//   std::size_t num_data() const;                // number of data points the samples index into
//   int generate_models(const std::uint32_t* sample, std::vector<Model>* models);
//       // appends the models fitted to the sample (indices, distinct) and returns how many; 0 for a
//       // degenerate sample. *models is cleared by the caller and has capacity for max_models.
//   double score_model(const Model& model, double bound, std::size_t* num_inliers) const;
//       // MSAC score, lower is better: sum_i min(e_i^2, threshold^2). Sets *num_inliers (e_i < threshold).
//       // May stop early and return any value > bound once the partial sum exceeds bound (*num_inliers is
//       // then meaningless), or once a sequential test says that the model is very likely no better than
//       // bound (PnP's SPRT: wrong with probability below 0.1 %); with bound = +inf it must score every point.
//   void refine_model(Model* model);             // local optimisation: a few iterations on the inliers of
//                                                // *model; may leave it unchanged. lo_ransac rescores it.
//
// Estimators keep their own preallocated buffers: nothing in the loop allocates.

struct RansacOptions {
  std::size_t max_iterations = 10000;   // samples drawn, at most
  std::size_t min_iterations = 10;      // samples drawn, at least (guards against a lucky early stop)
  double success_probability = 0.9999;  // adaptive bound: P(at least one all-inlier sample)
  std::uint64_t seed = 0x7472616b32616374ULL;
  bool local_optimization = true;  // refine_model() on every new best model
};

enum class RansacStatus {
  kSuccess,        // a model was found
  kNotEnoughData,  // fewer data than the sample size
  kNoModel,        // no sample gave a model
};

struct RansacStats {
  std::size_t iterations = 0;  // samples drawn
  std::size_t num_models = 0;  // models scored
  std::size_t num_local_optimizations = 0;
  std::size_t num_rejected_early =
      0;                        // models that the estimator's pre-test turned down (filled by callers: PnP's SPRT)
  std::size_t num_inliers = 0;  // of the best model
  double inlier_ratio = 0.0;
  double score = std::numeric_limits<double>::infinity();  // MSAC score of the best model
  double refinement_cost = 0.0;  // filled by callers that refine afterwards (robust cost, pixels^2)
  RansacStatus status = RansacStatus::kNoModel;
};

using t2a::SplitMix64;  // core/random.hpp

// Samples needed so that, with inlier ratio w and sample size s, one all-inlier sample is drawn with
// probability p.
inline std::size_t ransac_required_iterations(double w, std::size_t s, double p, std::size_t lo, std::size_t hi) {
  const double ws = std::pow(w, static_cast<double>(s));
  if (ws >= 1.0 - 1e-12) return lo;
  if (ws <= 0.0) return hi;
  const double n = std::log(1.0 - p) / std::log1p(-ws);
  if (!(n < static_cast<double>(hi))) return hi;
  const std::size_t k = static_cast<std::size_t>(std::ceil(n));
  return k < lo ? lo : k;
}

template <typename Estimator>
RansacStats lo_ransac(Estimator& estimator, const RansacOptions& options, typename Estimator::Model* best_model) {
  using Model = typename Estimator::Model;
  constexpr std::size_t s = Estimator::sample_size;
  RansacStats stats;
  const std::size_t n = estimator.num_data();
  if (n < s || n > std::numeric_limits<std::uint32_t>::max()) {
    stats.status = RansacStatus::kNotEnoughData;
    return stats;
  }
  SplitMix64 rng(options.seed);
  std::vector<Model> models;
  models.reserve(Estimator::max_models);
  std::uint32_t sample[s];
  double best_score = std::numeric_limits<double>::infinity();
  std::size_t best_inliers = 0;
  std::size_t required = options.max_iterations;
  const std::size_t lo = options.min_iterations, hi = options.max_iterations;

  for (std::size_t iter = 0; iter < required && iter < hi; ++iter) {
    stats.iterations = iter + 1;
    for (std::size_t k = 0; k < s; ++k) {
      bool again = true;
      while (again) {
        sample[k] = rng.below(static_cast<std::uint32_t>(n));
        again = false;
        for (std::size_t j = 0; j < k; ++j) again = again || sample[j] == sample[k];
      }
    }
    models.clear();
    estimator.generate_models(sample, &models);
    for (const Model& model : models) {
      ++stats.num_models;
      std::size_t inliers = 0;
      const double score = estimator.score_model(model, best_score, &inliers);
      if (!(score < best_score)) continue;
      best_score = score;
      best_inliers = inliers;
      *best_model = model;
      if (options.local_optimization) {
        Model refined = model;
        estimator.refine_model(&refined);
        ++stats.num_local_optimizations;
        std::size_t refined_inliers = 0;
        const double refined_score =
            estimator.score_model(refined, std::numeric_limits<double>::infinity(), &refined_inliers);
        if (refined_score < best_score) {
          best_score = refined_score;
          best_inliers = refined_inliers;
          *best_model = refined;
        }
      }
      required = ransac_required_iterations(static_cast<double>(best_inliers) / static_cast<double>(n), s,
                                            options.success_probability, lo, hi);
    }
  }
  if (best_score == std::numeric_limits<double>::infinity()) {
    stats.status = RansacStatus::kNoModel;
    return stats;
  }
  stats.status = RansacStatus::kSuccess;
  stats.score = best_score;
  stats.num_inliers = best_inliers;
  stats.inlier_ratio = static_cast<double>(best_inliers) / static_cast<double>(n);
  return stats;
}

}  // namespace t2a::geometry

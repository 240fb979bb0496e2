// The pipeline programs' flags (t2a-run, t2a-eval, t2a-spot, t2a-predict): one name per meaning, every pipeline
// default taken from pipeline::PipelineConfig::recommended() (what the main job runs) and the track model's from
// predict::PredictOptions. The library alone (no simulator), so that t2a-spot reads them without MuJoCo.
#pragma once

#include <t2a_cli.hpp>

#include <track2act/core/error.hpp>
#include <track2act/diffusion/samplers.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/pipeline/pipeline_config.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/predict/endpoint_refinement.hpp>
#include <track2act/predict/track_predictor.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

namespace t2a::cli {

// The flags every pipeline program renamed at once: the refinement became one option with values, and --steps
// (control steps in some programs, sampling steps in others) became --control-steps.
inline std::vector<Renamed> pipeline_renames() {
  return {{"--refine-endpoints", "--refine endpoints"},
          {"--refine-groups", "--refine groups"},
          {"--refine-changes", "--refine changes"},
          {"--steps", "--control-steps"}};
}

// The usual respaced step count of each sampler, where --sampling-steps is not given: the predictor's default for
// DDPM (250), and the counts the shipped models were measured with for DDIM (20) and DPM-Solver++ (10).
inline int usual_sampling_steps(diffusion::SamplerKind kind) {
  switch (kind) {
    case diffusion::SamplerKind::kDDPM: return predict::PredictOptions{}.sampler.steps;
    case diffusion::SamplerKind::kDDIM: return 20;
    case diffusion::SamplerKind::kDPMSolverPP2M: return 10;
  }
  return predict::PredictOptions{}.sampler.steps;
}

// --threads and --precision: how the networks compute.
struct ComputeFlags {
  int threads = 0;  // 0: every core
  std::string precision = "fp32";

  void add_to(CLI::App& app) {
    app.add_option("--threads", threads, "threads of the networks (0: every core; one gives bit-exact sums)")
        ->check(CLI::Range(0, 256))
        ->capture_default_str();
    app.add_option("--precision", precision,
                   "the networks' products: fp32 (the reference), bf16 (AVX512_BF16) or auto (bf16 where present)")
        ->check(CLI::IsMember({"fp32", "bf16", "auto"}))
        ->capture_default_str();
  }
  nn::Precision precision_value() const { return nn::parse_precision(precision); }
  nn::DiTOptions dit_options() const {
    nn::DiTOptions o;
    o.num_threads = threads;
    o.precision = precision_value();
    return o;
  }
  policy::ResidualPolicyOptions policy_options() const {
    policy::ResidualPolicyOptions o;
    o.num_threads = threads;
    o.precision = precision_value();
    return o;
  }
};

// --track-weights and how the track model samples: --sampler, --sampling-steps, --track-samples.
struct TrackModelFlags {
  std::string weights;
  std::string sampler = diffusion::sampler_name(predict::PredictOptions{}.sampler.kind);
  int sampling_steps = 0;  // 0: usual_sampling_steps(sampler)
  int samples = predict::PredictOptions{}.samples;
  CLI::Option* weights_option = nullptr;

  void add_to(CLI::App& app) {
    weights_option =
        app.add_option("--track-weights", weights, "the track model (safetensors)")->check(CLI::ExistingFile);
    app.add_option("--sampler", sampler, "the diffusion sampler: ddpm, ddim or dpmpp (DPM-Solver++ 2M)")
        ->check(CLI::IsMember({"ddpm", "ddim", "dpmpp"}))
        ->needs(weights_option)
        ->capture_default_str();
    app.add_option("--sampling-steps", sampling_steps, "respaced sampling steps (default: ddpm 250, ddim 20, dpmpp 10)")
        ->check(CLI::Range(1, 1000))
        ->needs(weights_option);
    app.add_option("--track-samples", samples, "the plan's tracks are the per-coordinate median of K samples")
        ->check(CLI::Range(1, 64))
        ->needs(weights_option)
        ->capture_default_str();
  }
  bool given() const { return !weights.empty(); }
  predict::PredictOptions predict_options() const {
    predict::PredictOptions o;
    o.sampler.kind = diffusion::parse_sampler(sampler);
    o.sampler.steps = sampling_steps > 0 ? sampling_steps : usual_sampling_steps(o.sampler.kind);
    o.samples = samples;
    return o;
  }
};

// One limit in centimetres ("0.2", with `unit` appended) or "none".
inline std::string limit_cm(double metres, const char* unit = "") {
  if (!(metres < policy::ResidualLimits::kNone)) return "none";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g%s", metres * 100.0, unit);
  return buf;
}

// "0.2,0.2,0.5" (centimetres, "none" for no limit): the form --max-residual-cm reads.
inline std::string residual_limits_cm(const policy::ResidualLimits& limits) {
  return limit_cm(limits.pre_grasp) + "," + limit_cm(limits.grasp) + "," + limit_cm(limits.move);
}

// The pipeline's stages and the executor's steps and trust region, over `config` (which starts as the
// recommended configuration): --align-goal / --no-align-goal, --refine, --motion (and its old forms --planar-motion /
// --no-planar-motion),
// --queries, --max-residual-cm, --control-steps. Call finish() after parsing.
class PipelineFlags {
 public:
  pipeline::PipelineConfig config = pipeline::PipelineConfig::recommended();

  void add_to(CLI::App& app) {
    align_ = config.align_goal.has_value();
    refine_ = config.refine_endpoints ? pipeline::PipelineConfig::kRecommendedRefinement : "none";
    limits_ = residual_limits_cm(config.executor.residual_limits);
    app.add_flag("--align-goal,!--no-align-goal", align_,
                 "register the goal image onto the start's view first, where the camera moved between them "
                 "(predict/goal_alignment.hpp; default: on)");
    app.add_option("--refine", refine_,
                   "refine the tracks' ends against the goal image: none; endpoints (each moving point's patch "
                   "matched near its end); groups (patches also turned, each object's matches lend their motion to "
                   "its other points); changes (groups, the goal's changes say which points move, and the points of an "
                   "object without texture are placed by region)")
        ->check(CLI::IsMember({"none", "endpoints", "groups", "changes"}))
        ->capture_default_str();
    app.add_option("--refine-prior", prior_,
                   "fraction of the image's larger side around the model's end: where a point's whole search is "
                   "ambiguous, its match is decided again among the windows that close to where the model put it "
                   "(0: off, the presets' default)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_flag_callback(
        "--refine-regions", [this] { regions_ = true; },
        "where no patch of an object matches (a surface without texture), place its points by the motion that "
        "explains the goal's changes over its region (predict/region_refinement.hpp; needs --refine changes, "
        "which has it on)");
    app.add_flag_callback(
        "--no-refine-regions", [this] { regions_ = false; }, "the region stage off");
    motion_ = policy::to_string(config.planner.motion);
    app.add_option("--motion", motion_,
                   "how plans model the object's motion: planar (kept on the table: turns about the vertical and "
                   "horizontal shifts), full (SE(3): lifts, tilts, flips) or auto (planar unless the tracks show "
                   "the object leaving the table)")
        ->check(CLI::IsMember({"auto", "planar", "full"}))
        ->capture_default_str();
    app.add_flag_callback(
        "--planar-motion", [this] { motion_ = "planar"; }, "the same as --motion planar");
    app.add_flag_callback(
        "--no-planar-motion", [this] { motion_ = "full"; }, "the same as --motion full");
    app.add_option("--queries", queries_,
                   "where tracks are asked for: grid (the reference's 20 x 20) or change (where the goal differs)")
        ->check(CLI::IsMember({"grid", "change"}))
        ->capture_default_str();
    app.add_option("--max-residual-cm", limits_,
                   "the residual mode's trust region: X or X,Y,Z cm (pre-grasp, grasp, move), each in (0, 100] or "
                   "none")
        ->capture_default_str();
    app.add_option("--control-steps", config.executor.max_steps, "control steps of an episode")
        ->check(CLI::Range(1, 10000))
        ->capture_default_str();
  }

  // Applies what the flags name to `config`; InvalidArgument naming the flag where a value is wrong.
  void finish() {
    if (!align_) config.align_goal.reset();
    if (align_ && !config.align_goal) config.align_goal = predict::GoalAlignmentOptions{};
    config.refine_endpoints.reset();
    if (refine_ != "none") config.refine_endpoints = predict::EndpointRefinementOptions::preset(refine_);
    if (prior_ >= 0.0) {
      if (!config.refine_endpoints) throw InvalidArgument("--refine-prior needs a refinement (--refine is none)");
      config.refine_endpoints->prior_radius_fraction = prior_;
    }
    if (regions_ && *regions_ && refine_ != "changes") throw InvalidArgument("--refine-regions needs --refine changes");
    if (regions_ && config.refine_endpoints) config.refine_endpoints->refine_regions = *regions_;
    config.planner.motion = policy::motion_model_from_string(motion_);
    config.change_queries.reset();
    if (queries_ == "change") config.change_queries = predict::ChangeQueryOptions{};
    try {
      config.executor.residual_limits = policy::parse_residual_limits_cm(limits_);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument(std::string("--max-residual-cm: ") + e.what());
    }
  }

  const std::string& refinement_name() const { return refine_; }

 private:
  bool align_ = true;
  std::string refine_;
  double prior_ = -1.0;          // unset: the preset's
  std::optional<bool> regions_;  // unset: the preset's
  std::string queries_ = "grid";
  std::string motion_;
  std::string limits_;
};

// "pre-grasp 0.2 cm, grasp 0.2 cm, move none".
inline std::string describe(const policy::ResidualLimits& limits) {
  return "pre-grasp " + limit_cm(limits.pre_grasp, " cm") + ", grasp " + limit_cm(limits.grasp, " cm") + ", move " +
         limit_cm(limits.move, " cm");
}

}  // namespace t2a::cli

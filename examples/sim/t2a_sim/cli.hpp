// Command-line pieces shared by t2a-run and t2a-eval: integer flags and the plan source
// (--track-weights FILE | --oracle-tracks | --expert, with --sampler / --sampling-steps / --track-samples) and
// --precision.
#pragma once

#include "episode.hpp"

#include <t2a_flags.hpp>

#include <track2act/diffusion/samplers.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace t2a::sim {

inline long parse_int_flag(const std::string& flag, const std::string& v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || x < lo || x > hi) {
    throw InvalidArgument(flag + " must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                          ", got '" + v + "'");
  }
  return x;
}

// --track-samples K: the plan's tracks are the per-coordinate median of K samples (PredictOptions::samples).
inline int track_samples_flag(std::map<std::string, std::string>& a) {
  return a.count("--track-samples") ? static_cast<int>(parse_int_flag("--track-samples", a["--track-samples"], 1, 64))
                                    : 1;
}

// --precision fp32|bf16|auto: the products of the track model and the policy (nn::Precision; default fp32).
inline nn::Precision precision_flag(std::map<std::string, std::string>& a) {
  return a.count("--precision") ? nn::parse_precision(a["--precision"]) : nn::Precision::fp32;
}

// Sets config.plan_source (and the predictor and its sampler for --track-weights) from the flags; the returned
// predictor, if any, must outlive the episodes. Oracle tracks and untrained weights are announced on stderr.
// --queries grid|change: where tracks are asked for (EpisodeConfig::change_queries); --planar-motion,
// --refine-endpoints, --refine-groups, --refine-changes; --align-goal (EpisodeConfig::align_goal).
inline std::unique_ptr<predict::TrackPredictor> choose_plan_source(std::map<std::string, std::string>& a,
                                                                   EpisodeConfig& config, int threads,
                                                                   const char* program) {
  const int sources = static_cast<int>(a.count("--track-weights") + a.count("--oracle-tracks") + a.count("--expert"));
  if (sources != 1) throw InvalidArgument("give exactly one of --track-weights FILE, --oracle-tracks, --expert");
  std::unique_ptr<predict::TrackPredictor> predictor;
  if (a.count("--track-weights")) {
    config.plan_source = PlanSource::kTrackModel;
    warn_if_untrained(a["--track-weights"], program);
    nn::DiTOptions o;
    o.num_threads = threads;
    o.precision = precision_flag(a);
    predictor = std::make_unique<predict::TrackPredictor>(predict::TrackPredictor::load(a["--track-weights"], o));
    auto& s = config.predict_options.sampler;
    s.kind = diffusion::parse_sampler(a.count("--sampler") ? a["--sampler"] : "ddim");
    s.steps = a.count("--sampling-steps")
                  ? static_cast<int>(parse_int_flag("--sampling-steps", a["--sampling-steps"], 1, 1000))
                  : (s.kind == diffusion::SamplerKind::kDDPM ? 250 : 20);
    config.predict_options.samples = track_samples_flag(a);
    config.predictor = predictor.get();
  } else if (a.count("--expert")) {
    config.plan_source = PlanSource::kExpert;
  } else {
    config.plan_source = PlanSource::kOracleTracks;
    std::fprintf(stderr,
                 "%s: ORACLE TRACKS: plans are made from the simulator's exact tracks, not from a track model;\n"
                 "         this checks everything after the track model (PnP, smoothing, plan, executor, robot).\n",
                 program);
  }
  if (a.count("--track-samples") && !predictor) throw InvalidArgument("--track-samples needs --track-weights");
  // --planar-motion: plans keep the objects on the table (TrackPlannerOptions::planar_motion).
  config.planner.planar_motion = a.count("--planar-motion") > 0;
  config.refine_endpoints = flags::refinement(a);  // --refine-endpoints | --refine-groups | --refine-changes
  if (a.count("--align-goal")) config.align_goal = predict::GoalAlignmentOptions{};
  if (a.count("--queries")) {
    if (a["--queries"] == "change") {
      config.change_queries = predict::ChangeQueryOptions{};
    } else if (a["--queries"] != "grid") {
      throw InvalidArgument("--queries must be grid or change, got '" + a["--queries"] + "'");
    }
  }
  return predictor;
}

// --vary SPEC: scene and sensor variation (variation_spec.hpp parse_variation), over the task files' own.
inline void variation_flag(const std::map<std::string, std::string>& a, EpisodeConfig& config) {
  if (const auto it = a.find("--vary"); it != a.end()) config.variation = parse_variation(it->second, "--vary");
}

// The --vary lines of the programs' usage.
inline std::string variation_usage() {
  std::string s =
      "--vary F[=L][,F[=L]...] | realistic: scene and sensor variation, seeded by the episode's seed, one stream per\n"
      "        factor (a factor alone: its realistic level; 'realistic': all of them). Factors (unit, realistic, "
      "max):\n";
  for (const auto& f : factor_table()) {
    char line[160];
    std::snprintf(line, sizeof line, "          %-14s %-26s %6g %6g\n", f.name, f.unit, f.realistic, f.max);
    s += line;
  }
  return s;
}

// --max-residual-cm X or X,Y,Z: the residual mode's trust region (flags::residual_limits). Without it: no limit.
inline void residual_limit_flag(const std::map<std::string, std::string>& a, EpisodeConfig& config) {
  if (const auto limits = flags::residual_limits(a)) config.residual_limits = *limits;
}

// "pre-grasp 0.2 cm, grasp 0.2 cm, move none".
inline std::string describe(const policy::ResidualLimits& limits) {
  const auto cm = [](double m) {
    if (!(m < policy::ResidualLimits::kNone)) return std::string("none");
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g cm", m * 100.0);
    return std::string(buf);
  };
  return "pre-grasp " + cm(limits.pre_grasp) + ", grasp " + cm(limits.grasp) + ", move " + cm(limits.move);
}

}  // namespace t2a::sim

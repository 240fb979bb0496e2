// The simulator's command-line pieces, shared by t2a-run, t2a-eval and t2a-spot --emulated, over the programs'
// common flags (t2a_cli.hpp): the plan source (--track-weights FILE | --oracle-tracks | --expert), the start
// jitter and the scene and sensor variation (--vary).
#pragma once

#include "episode.hpp"

#include <t2a_pipeline_flags.hpp>

#include <cstdio>
#include <memory>
#include <string>

namespace t2a::sim {

// The lines of --help that list the --vary factors.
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

// Sets config's plan source from the flags (and loads the predictor, which must outlive the episodes): exactly one
// of the track model, the oracle tracks and the expert. Oracle tracks and untrained weights are announced on stderr.
inline std::unique_ptr<predict::TrackPredictor> plan_source(const cli::TrackModelFlags& track,
                                                            const cli::ComputeFlags& compute, bool oracle_tracks,
                                                            bool expert, EpisodeConfig& config, const char* program) {
  const int sources = (track.given() ? 1 : 0) + (oracle_tracks ? 1 : 0) + (expert ? 1 : 0);
  if (sources != 1) throw InvalidArgument("give exactly one of --track-weights FILE, --oracle-tracks, --expert");
  std::unique_ptr<predict::TrackPredictor> predictor;
  if (track.given()) {
    config.plan_source = PlanSource::kTrackModel;
    warn_if_untrained(track.weights, program);
    predictor =
        std::make_unique<predict::TrackPredictor>(predict::TrackPredictor::load(track.weights, compute.dit_options()));
    config.predict_options = track.predict_options();
    config.predictor = predictor.get();
  } else if (expert) {
    config.plan_source = PlanSource::kExpert;
  } else {
    config.plan_source = PlanSource::kOracleTracks;
    std::fprintf(stderr,
                 "%s: ORACLE TRACKS: plans are made from the simulator's exact tracks, not from a track model;\n"
                 "         this checks everything after the track model (PnP, smoothing, plan, executor, robot).\n",
                 program);
  }
  return predictor;
}

// Where an episode's plan comes from, the pipeline's settings and the scene: every flag that t2a-run and t2a-eval
// share. add_to() binds them; apply() fills an EpisodeConfig once the command line is parsed.
struct EpisodeFlags {
  cli::TrackModelFlags track;
  cli::ComputeFlags compute;
  cli::PipelineFlags pipeline;
  bool oracle_tracks = false;
  bool expert = false;
  double jitter = 0.02;  // m
  std::string vary;
  std::string grasp = "weld";

  void add_to(CLI::App& app) {
    track.add_to(app);
    app.add_flag("--oracle-tracks", oracle_tracks,
                 "plan from the simulator's exact tracks (checks everything after the track model)");
    app.add_flag("--expert", expert, "the scripted expert's plan from the true object state");
    compute.add_to(app);
    pipeline.add_to(app);
    app.add_option("--jitter", jitter, "each object's start moved by up to this on each axis, m")
        ->check(CLI::Range(0.0, 0.1))
        ->capture_default_str();
    app.add_option("--vary", vary, "scene and sensor variation (the factors are listed below)");
    app.add_option("--grasp", grasp,
                   "weld (a weld made when the closing fingers reach the object) or contact (the fingers' friction "
                   "alone holds it)")
        ->check(CLI::IsMember({"weld", "contact"}))
        ->capture_default_str();
    app.footer(variation_usage());
  }

  // The plan source (plan_source()), the pipeline and the variation.
  std::unique_ptr<predict::TrackPredictor> apply(EpisodeConfig& config, const char* program) {
    pipeline.finish();
    config.pipeline = pipeline.config;
    config.position_jitter = jitter;
    config.grasp = grasp == "contact" ? GraspModel::kContact : GraspModel::kWeld;
    if (!vary.empty()) config.variation = parse_variation(vary, "--vary");
    return plan_source(track, compute, oracle_tracks, expert, config, program);
  }
};

}  // namespace t2a::sim

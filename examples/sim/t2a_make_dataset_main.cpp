// t2a-make-dataset: training data for the track model and the residual policy from the simulated robot
// (t2a-make-dataset --help lists the flags and their defaults). Writes DIR/tracks_NNNN.safetensors,
// DIR/demos_NNNN.safetensors and DIR/manifest.json (t2a_sim/dataset.hpp), which records the command.
// The demos' plans use the plain planner unless --planar-motion and --refine say otherwise (the main job's planner
// is --planar-motion --refine changes), so that a dataset's command keeps meaning the same data.
#include <t2a_cli.hpp>
#include <t2a_sim/cli.hpp>
#include <t2a_sim/dataset.hpp>

#include <track2act/predict/track_predictor.hpp>

#include <cstdio>
#include <exception>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace {

// "0.7,1.3" -> (0.7, 1.3), each in 0..10 and MIN <= MAX; InvalidArgument naming --track-scale otherwise.
std::pair<double, double> parse_track_scale(const std::string& v) {
  const auto comma = v.find(',');
  const auto number = [&v](const std::string& part) {
    std::size_t used = 0;
    double x = -1.0;
    try {
      x = std::stod(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (part.empty() || used != part.size() || !(x >= 0.0 && x <= 10.0)) {
      throw t2a::InvalidArgument("--track-scale must be MIN,MAX, each in 0..10, got '" + v + "'");
    }
    return x;
  };
  if (comma == std::string::npos) throw t2a::InvalidArgument("--track-scale must be MIN,MAX, got '" + v + "'");
  const double lo = number(v.substr(0, comma)), hi = number(v.substr(comma + 1));
  if (lo > hi) throw t2a::InvalidArgument("--track-scale: MIN must not exceed MAX, got '" + v + "'");
  return {lo, hi};
}

// "dpmpp:10" -> the demos' sampler; InvalidArgument naming --demo-sampler otherwise.
t2a::diffusion::SamplerOptions parse_demo_sampler(const std::string& v) {
  const auto colon = v.find(':');
  if (colon == std::string::npos) throw t2a::InvalidArgument("--demo-sampler must be KIND:STEPS, got '" + v + "'");
  t2a::diffusion::SamplerOptions o;
  try {
    o.kind = t2a::diffusion::parse_sampler(v.substr(0, colon));
  } catch (const std::exception& e) {
    throw t2a::InvalidArgument(std::string("--demo-sampler: ") + e.what());
  }
  o.steps = static_cast<int>(t2a::cli::parse_int("--demo-sampler steps", v.substr(colon + 1), 1, 1000));
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  namespace ds = t2a::sim::dataset;
  ds::DatasetOptions o;
  CLI::App app{"Training data for the track model and the residual policy from the simulated robot.",
               "t2a-make-dataset"};
  std::string vary, demonstrator = "oracle-plan", track_scale, demo_sampler = "dpmpp:10", refine = "none";
  o.demo_predicted_fraction = 0.5;
  app.add_option("--out", o.out_dir, "the dataset's folder")->required();
  app.add_option("--track-samples", o.track_samples, "track samples (start, goal, exact tracks)")
      ->check(CLI::Range(0, 10000000))
      ->capture_default_str();
  app.add_option("--demo-episodes", o.demo_episodes, "demonstration episodes for the residual policy")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_option("--samples-per-shard", o.samples_per_shard)->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--episodes-per-shard", o.episodes_per_shard)->check(CLI::Range(1, 10000))->capture_default_str();
  app.add_option("--demo-steps", o.demo_steps, "control steps of a demo")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--grid-fraction", o.grid_fraction,
                 "track samples that query the 20x20 grid (the rest put a quarter of their points on the object)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--block-fraction", o.block_fraction,
                 "track samples that move a stepped block (a kind no evaluation task holds)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--lift-fraction", o.lift_fraction,
                 "box and block track samples whose goal leaves the table: lifted, half of them also tilted")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--vary", vary, "the track samples' scene and sensor variation (as t2a-eval --vary)");
  app.add_option("--seed", o.seed, "the dataset's seed")->check(CLI::Range(0ULL, 4294967295ULL))->capture_default_str();
  app.add_option("--demonstrator", demonstrator, "who labels the demos: oracle-plan or expert (dataset.hpp)")
      ->capture_default_str();
  app.add_option("--track-scale", track_scale,
                 "MIN,MAX: the policy's plan from the exact tracks' motion scaled by a factor in [MIN, MAX] "
                 "(default 0.3,1.4)");
  app.add_option("--exact-fraction", o.demo_exact_fraction, "demos whose policy plan keeps the exact tracks")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  auto* weights = app.add_option("--demo-track-weights", o.demo_track_model,
                                 "a track model: a fraction of the demos' plans come from its predictions");
  app.add_option("--predicted-fraction", o.demo_predicted_fraction, "that fraction")
      ->check(CLI::Range(0.0, 1.0))
      ->needs(weights)
      ->capture_default_str();
  app.add_option("--demo-sampler", demo_sampler, "KIND:STEPS: how that model samples")
      ->needs(weights)
      ->capture_default_str();
  app.add_flag("--planar-motion,!--no-planar-motion", o.demo_planar_motion,
               "the demos' plans keep the objects on the table (default: off)");
  app.add_option("--refine", refine,
                 "the demos' predicted tracks refined against the goal render (as t2a-run --refine)")
      ->check(CLI::IsMember({"none", "endpoints", "groups", "changes"}))
      ->capture_default_str();
  app.footer(t2a::sim::variation_usage());
  const std::vector<t2a::cli::Renamed> renamed = {{"--refine-endpoints", "--refine endpoints"},
                                                  {"--refine-groups", "--refine groups"},
                                                  {"--refine-changes", "--refine changes"}};
  if (const int rc = t2a::cli::parse(app, argc, argv, renamed); rc >= 0) return rc;
  t2a::diffusion::SamplerOptions sampler_options;
  try {
    if (!vary.empty()) o.variation = t2a::sim::parse_variation(vary, "--vary");
    try {
      o.demonstrator = ds::demonstrator_from_string(demonstrator);
    } catch (const std::exception& e) {
      throw t2a::InvalidArgument(std::string("--demonstrator: ") + e.what());
    }
    if (!track_scale.empty()) std::tie(o.demo_track_scale_min, o.demo_track_scale_max) = parse_track_scale(track_scale);
    o.demo_refine_endpoints = refine == "endpoints";
    o.demo_refine_groups = refine == "groups";
    o.demo_refine_changes = refine == "changes";
    if (!o.demo_track_model.empty()) {
      if (o.demonstrator != ds::Demonstrator::kOraclePlan) {
        throw t2a::InvalidArgument("--demo-track-weights needs the oracle-plan demonstrator");
      }
      sampler_options = parse_demo_sampler(demo_sampler);
    } else {
      o.demo_predicted_fraction = 0.0;
    }
  } catch (const t2a::InvalidArgument& e) {
    std::fprintf(stderr, "t2a-make-dataset: %s (see --help)\n", e.what());
    return 2;
  }
  for (int i = 0; i < argc; ++i) o.command += (i ? " " : "") + std::string(argv[i]);
  o.progress = [](const std::string& line) { std::fprintf(stderr, "t2a-make-dataset: %s\n", line.c_str()); };
  try {
    std::optional<t2a::predict::TrackPredictor> predictor;
    if (!o.demo_track_model.empty()) {
      predictor.emplace(t2a::predict::TrackPredictor::load(o.demo_track_model, 1));
      o.demo_predict_tracks = [&predictor, sampler_options](const t2a::io::Image& start, const t2a::io::Image& goal,
                                                            const t2a::Points2f& queries, std::uint32_t seed) {
        t2a::predict::PredictOptions po;
        po.sampler = sampler_options;
        po.seed = seed;
        return predictor->predict(start, goal, queries, po);
      };
    }
    const auto s = ds::write_dataset(o);
    std::printf(
        "wrote %s: %d track samples in %.1f s, %d demo episodes in %.1f s (the demonstrator reached the goal in %d of "
        "%d)\n",
        o.out_dir.c_str(), o.track_samples, s.track_seconds, o.demo_episodes, s.demo_seconds, s.demo_successes,
        o.demo_episodes);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-make-dataset: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

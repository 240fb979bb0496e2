// t2a-make-dataset: training data for the track model and the residual policy from the simulated robot.
//   t2a-make-dataset --out DIR [--track-samples N] [--demo-episodes E] [--samples-per-shard K]
//                    [--episodes-per-shard K] [--demo-steps T] [--grid-fraction F] [--block-fraction F] [--vary SPEC]
//                    [--seed S] [--demonstrator oracle-plan|expert] [--track-scale MIN,MAX] [--exact-fraction F]
//                    [--demo-track-weights M [--predicted-fraction F] [--demo-sampler KIND:STEPS]]
//                    [--planar-motion] [--refine-endpoints | --refine-groups | --refine-changes]
// --planar-motion, --refine-endpoints, --refine-groups, --refine-changes: the demos' plans are made as the main job's
// (t2a-eval's flags of the names).
// --demonstrator: who labels the demos (dataset.hpp Demonstrator; default oracle-plan).
// --demo-track-weights: in a fraction F (default 0.5) of the oracle-plan demos the policy's plan comes from this track
// model's predictions (sampler default dpmpp:10, seeded per episode), the plans the policy will correct.
// --track-scale, --exact-fraction: how the oracle-plan demos degrade the tracks of the policy's plan (DemoOptions).
// --grid-fraction F: that fraction of the track samples query the default 20x20 grid (as the episodes do), the rest
// put a quarter of their points on the object (dataset.hpp QueryLayout).
// --vary SPEC: the track samples' scenes and images varied as t2a-eval --vary does (t2a_sim/variation.hpp).
// --block-fraction F: that fraction of the track samples move a stepped block (a kind no evaluation task holds)
// instead of a box, drawer or door: more shapes and heights moving, away from the held-out TG kinds.
// Writes DIR/tracks_NNNN.safetensors, DIR/demos_NNNN.safetensors and DIR/manifest.json (t2a_sim/dataset.hpp).
#include <t2a_sim/dataset.hpp>

#include <track2act/predict/track_predictor.hpp>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <optional>
#include <string>

namespace {

const char* kUsage =
    "usage: t2a-make-dataset --out DIR [--track-samples N] [--demo-episodes E] [--samples-per-shard K]\n"
    "                        [--episodes-per-shard K] [--demo-steps T] [--grid-fraction F] [--block-fraction F]\n"
    "                        [--vary SPEC (the track samples' scene and sensor variation; t2a-eval --help)]\n"
    "                        [--seed S] [--demonstrator oracle-plan|expert] [--track-scale MIN,MAX]\n"
    "                        [--exact-fraction F]\n"
    "                        [--demo-track-weights M [--predicted-fraction F] [--demo-sampler KIND:STEPS]]\n"
    "                        [--planar-motion] [--refine-endpoints | --refine-groups | --refine-changes]\n"
    "  defaults: 1000 track samples, 50 demo episodes of 50 steps, 256 samples and 16 episodes per shard,\n"
    "  grid fraction 0 (every track sample puts a quarter of its points on the object), block fraction 0 (no\n"
    "  stepped blocks), seed 0, demonstrator oracle-plan (labels: the exact-track plan; the policy's plan: from\n"
    "  degraded tracks, their motion scaled by 1 in a fraction 0.25 of the episodes (--exact-fraction), else by a\n"
    "  factor in [0.3, 1.4] (--track-scale));\n"
    "  with --demo-track-weights a fraction 0.5 (--predicted-fraction) of the plans come from that track model's\n"
    "  predictions (--demo-sampler, default dpmpp:10); --planar-motion, --refine-endpoints, --refine-groups and\n"
    "  --refine-changes make the demos' plans as t2a-eval's flags of the same names do (off by default)\n";

struct UsageError : std::exception {
  std::string what_;
  explicit UsageError(std::string w) : what_(std::move(w)) {}
  const char* what() const noexcept override { return what_.c_str(); }
};

double parse_number(const std::string& flag, const std::string& v, double lo, double hi) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !(x >= lo && x <= hi)) {
    char range[64];
    std::snprintf(range, sizeof range, "[%g, %g]", lo, hi);
    throw UsageError(flag + " must be a number in " + range + ", got '" + v + "'");
  }
  return x;
}

long long parse_int(const std::string& flag, const std::string& v, long long lo, long long hi) {
  char* end = nullptr;
  const long long x = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || x < lo || x > hi) {
    throw UsageError(flag + " must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" + v +
                     "'");
  }
  return x;
}

}  // namespace

int main(int argc, char** argv) {
  namespace ds = t2a::sim::dataset;
  ds::DatasetOptions o;
  t2a::diffusion::SamplerOptions sampler_options;
  try {
    std::map<std::string, std::string> a;
    for (int i = 1; i < argc; ++i) {
      const std::string k = argv[i];
      if (k == "--help" || k == "-h") {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (k == "--planar-motion" || k == "--refine-endpoints" || k == "--refine-groups" ||
          k == "--refine-changes") {  // switches, without a value
        if (a.count(k)) throw UsageError(k + " given twice");
        a[k] = "";
        continue;
      }
      static const char* known[] = {"--out",
                                    "--track-samples",
                                    "--demo-episodes",
                                    "--samples-per-shard",
                                    "--episodes-per-shard",
                                    "--demo-steps",
                                    "--grid-fraction",
                                    "--block-fraction",
                                    "--vary",
                                    "--seed",
                                    "--demonstrator",
                                    "--track-scale",
                                    "--exact-fraction",
                                    "--demo-track-weights",
                                    "--predicted-fraction",
                                    "--demo-sampler"};
      bool ok = false;
      for (const char* n : known) ok = ok || k == n;
      if (!ok) throw UsageError("unknown argument '" + k + "'");
      if (i + 1 >= argc) throw UsageError(k + " needs a value");
      if (a.count(k)) throw UsageError(k + " given twice");
      a[k] = argv[++i];
    }
    if (!a.count("--out") || a["--out"].empty()) throw UsageError("--out DIR is required");
    o.out_dir = a["--out"];
    if (a.count("--track-samples"))
      o.track_samples = static_cast<int>(parse_int("--track-samples", a["--track-samples"], 0, 10000000));
    if (a.count("--demo-episodes"))
      o.demo_episodes = static_cast<int>(parse_int("--demo-episodes", a["--demo-episodes"], 0, 1000000));
    if (a.count("--samples-per-shard"))
      o.samples_per_shard = static_cast<int>(parse_int("--samples-per-shard", a["--samples-per-shard"], 1, 100000));
    if (a.count("--episodes-per-shard"))
      o.episodes_per_shard = static_cast<int>(parse_int("--episodes-per-shard", a["--episodes-per-shard"], 1, 10000));
    if (a.count("--demo-steps"))
      o.demo_steps = static_cast<int>(parse_int("--demo-steps", a["--demo-steps"], 1, 10000));
    if (a.count("--grid-fraction")) o.grid_fraction = parse_number("--grid-fraction", a["--grid-fraction"], 0.0, 1.0);
    if (a.count("--vary")) {
      try {
        o.variation = t2a::sim::parse_variation(a["--vary"], "--vary");
      } catch (const t2a::InvalidArgument& e) {
        throw UsageError(e.what());
      }
    }
    if (a.count("--block-fraction"))
      o.block_fraction = parse_number("--block-fraction", a["--block-fraction"], 0.0, 1.0);
    if (a.count("--exact-fraction")) {
      o.demo_exact_fraction = parse_number("--exact-fraction", a["--exact-fraction"], 0.0, 1.0);
    }
    if (a.count("--track-scale")) {
      const std::string& v = a["--track-scale"];
      const auto comma = v.find(',');
      if (comma == std::string::npos) throw UsageError("--track-scale must be MIN,MAX, got '" + v + "'");
      o.demo_track_scale_min = parse_number("--track-scale", v.substr(0, comma), 0.0, 10.0);
      o.demo_track_scale_max = parse_number("--track-scale", v.substr(comma + 1), 0.0, 10.0);
      if (o.demo_track_scale_min > o.demo_track_scale_max) {
        throw UsageError("--track-scale: MIN must not exceed MAX, got '" + v + "'");
      }
    }
    if (a.count("--demonstrator")) {
      try {
        o.demonstrator = ds::demonstrator_from_string(a["--demonstrator"]);
      } catch (const std::exception& e) {
        throw UsageError(std::string("--demonstrator: ") + e.what());
      }
    }
    o.demo_planar_motion = a.count("--planar-motion") > 0;
    o.demo_refine_endpoints = a.count("--refine-endpoints") > 0;
    o.demo_refine_groups = a.count("--refine-groups") > 0;
    o.demo_refine_changes = a.count("--refine-changes") > 0;
    if (o.demo_refine_endpoints + o.demo_refine_groups + o.demo_refine_changes > 1) {
      throw UsageError("--refine-endpoints, --refine-groups and --refine-changes exclude each other");
    }
    if (a.count("--seed")) o.seed = static_cast<std::uint64_t>(parse_int("--seed", a["--seed"], 0, 4294967295LL));
    if ((a.count("--predicted-fraction") || a.count("--demo-sampler")) && !a.count("--demo-track-weights")) {
      throw UsageError("--predicted-fraction and --demo-sampler need --demo-track-weights");
    }
    if (a.count("--demo-track-weights")) {
      if (o.demonstrator != ds::Demonstrator::kOraclePlan) {
        throw UsageError("--demo-track-weights needs the oracle-plan demonstrator");
      }
      o.demo_track_model = a["--demo-track-weights"];
      o.demo_predicted_fraction = a.count("--predicted-fraction")
                                      ? parse_number("--predicted-fraction", a["--predicted-fraction"], 0.0, 1.0)
                                      : 0.5;
      const std::string sampler = a.count("--demo-sampler") ? a["--demo-sampler"] : "dpmpp:10";
      const auto colon = sampler.find(':');
      if (colon == std::string::npos) throw UsageError("--demo-sampler must be KIND:STEPS, got '" + sampler + "'");
      try {
        sampler_options.kind = t2a::diffusion::parse_sampler(sampler.substr(0, colon));
      } catch (const std::exception& e) {
        throw UsageError(std::string("--demo-sampler: ") + e.what());
      }
      sampler_options.steps = static_cast<int>(parse_int("--demo-sampler steps", sampler.substr(colon + 1), 1, 1000));
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "t2a-make-dataset: %s\n%s", e.what(), kUsage);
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

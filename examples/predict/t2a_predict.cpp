// t2a-predict: predicts point tracks from an initial and a goal image (t2a-predict --help lists the flags).
//   t2a-predict --init A.png --goal B.png --track-weights M.safetensors --out tracks.json [--points grid:20|FILE.json]
//               [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--spacing S] [--eta E] [--seed S]
//               [--noise FILE.safetensors] [--track-samples K] [--threads T] [--precision fp32|bf16|auto]
//               [--overlay tracks.png]
// --sampling-steps N respaces the 1000 training steps to N ("N" in IDDPM's space_timesteps; defaults as every
// program's: ddpm 250, ddim 20, dpmpp 10); --spacing overrides it with any IDDPM spacing string ("ddim50",
// "10,20,30"). --eta: DDIM's eta (0).
// --points FILE.json: a JSON array of [x, y] pairs in pixels of the initial image (inside it).
// --noise: tensors 'initial' (2H, P) and 'step_0' .. 'step_{N-1}' in sampling order ((K, 2H, P) with
// --track-samples K).
// tracks.json: "tracks" (P lists of H [x, y] pairs in input pixels, step 0 = the query point), "image_size", and
// with K > 1 "samples" (K such lists). The overlay draws the (first) tracks on the initial image.
// Bad input: one line on stderr and exit status 1 (2 for a bad command line).
#include <track2act/core/tracks.hpp>
#include <track2act/diffusion/samplers.hpp>
#include <track2act/io/image.hpp>
#include <track2act/io/overlay.hpp>
#include <track2act/io/points_io.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/io/tracks_io.hpp>
#include <track2act/predict/track_predictor.hpp>

#include <t2a_pipeline_flags.hpp>

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace {

t2a::Points2f load_points(const std::string& spec, t2a::ImageSize size) {
  if (spec.rfind("grid:", 0) == 0) {
    const int g = static_cast<int>(t2a::cli::parse_int("--points grid:N", spec.substr(5), 2, 200));
    return t2a::default_query_grid(size, g);
  }
  return t2a::io::load_points_json(spec, size);
}

std::vector<float> read_noise_tensor(const t2a::io::SafeTensors& f, const std::string& name, int samples, int c, int p,
                                     int s) {
  if (!f.contains(name)) throw t2a::NotFoundError(f.source() + ": no tensor '" + name + "'");
  const auto& shape = f.info(name).shape;
  const bool ok =
      (samples == 1 && shape == std::vector<std::int64_t>{c, p}) || shape == std::vector<std::int64_t>{samples, c, p};
  if (!ok) {
    throw t2a::ShapeError(f.source() + ": tensor '" + name + "' has shape " + t2a::io::shape_string(shape) +
                          ", expected (" + (samples > 1 ? std::to_string(samples) + ", " : std::string()) +
                          std::to_string(c) + ", " + std::to_string(p) + ")");
  }
  const auto all = f.to_float(name);
  const std::size_t n = static_cast<std::size_t>(c) * static_cast<std::size_t>(p);
  return {all.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(s) * n),
          all.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(s + 1) * n)};
}

t2a::diffusion::NoiseFn load_noise(const std::string& path, int samples, int steps, int c, int p) {
  const auto f = t2a::io::SafeTensors::open(path);
  t2a::diffusion::NoiseTensors nt;
  for (int s = 0; s < samples; ++s) {
    nt.initial.push_back(read_noise_tensor(f, "initial", samples, c, p, s));
    nt.steps.emplace_back();
    for (int k = 0; k < steps; ++k)
      nt.steps.back().push_back(read_noise_tensor(f, "step_" + std::to_string(k), samples, c, p, s));
  }
  return t2a::diffusion::tensor_noise(std::move(nt), c, p);
}

// What the command line asks for.
struct Request {
  std::string init_path, goal_path, points = "grid:20", noise_path, spacing, out_path, overlay_path;
  double eta = 0.0;
  long seed = 0;
  t2a::cli::TrackModelFlags track;
  t2a::cli::ComputeFlags compute;
};

int run(const Request& r) {
  t2a::predict::PredictOptions o = r.track.predict_options();
  o.sampler.spacing = r.spacing;
  o.sampler.eta = r.eta;
  o.seed = static_cast<std::uint64_t>(r.seed);
  const t2a::io::Image init = t2a::io::load_image(r.init_path, 3);
  const t2a::io::Image goal = t2a::io::load_image(r.goal_path, 3);
  const t2a::Points2f query = load_points(r.points, init.size());
  auto predictor = t2a::predict::TrackPredictor::load(r.track.weights, r.compute.dit_options());
  const int steps = o.sampler.schedule().size();
  if (!r.noise_path.empty()) {
    o.noise = load_noise(r.noise_path, o.samples, steps, 2 * predictor.horizon(), static_cast<int>(query.rows()));
  }
  const bool tty = isatty(2) != 0;
  const auto start = std::chrono::steady_clock::now();
  if (tty) {
    o.progress = [&](int done, int total) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double rate = done / std::max(s, 1e-9);
      const int width = 30, filled = width * done / total;
      std::fprintf(stderr, "\r[%s%s] %d/%d steps  %.1f steps/s  %.1f s left ",
                   std::string(static_cast<std::size_t>(filled), '#').c_str(),
                   std::string(static_cast<std::size_t>(width - filled), '.').c_str(), done, total, rate,
                   (total - done) / std::max(rate, 1e-9));
      if (done == total) std::fprintf(stderr, "\n");
    };
  }
  const auto samples = predictor.predict_samples(init, goal, query, o);
  nlohmann::json j = t2a::io::tracks_to_json(samples.front());
  j["sampler"] = t2a::diffusion::sampler_name(o.sampler.kind);
  j["steps"] = steps;
  j["seed"] = o.seed;
  if (samples.size() > 1) {
    nlohmann::json all = nlohmann::json::array();
    for (const auto& t : samples) all.push_back(t2a::io::tracks_to_json(t)["tracks"]);
    j["samples"] = std::move(all);
  }
  {
    std::ofstream f(r.out_path, std::ios::trunc);
    if (!f) throw t2a::IoError(r.out_path + ": cannot open for writing");
    f << j.dump() << '\n';
    if (!f) throw t2a::IoError(r.out_path + ": write failed");
  }
  if (!r.overlay_path.empty()) t2a::io::save_png(t2a::io::draw_tracks(init, samples.front()), r.overlay_path);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Predicts point tracks from an initial and a goal image with the track model.", "t2a-predict"};
  Request r;
  app.add_option("--init", r.init_path, "the initial image")->required()->check(CLI::ExistingFile);
  app.add_option("--goal", r.goal_path, "the goal image")->required()->check(CLI::ExistingFile);
  r.track.add_to(app);
  r.track.weights_option->required();
  r.compute.add_to(app);
  app.add_option("--points", r.points, "grid:N (N x N over the image) or a JSON file of [x, y] pixels")
      ->capture_default_str();
  app.add_option("--spacing", r.spacing,
                 "an IDDPM spacing string (\"ddim50\", \"10,20,30\"): overrides the step count");
  app.add_option("--eta", r.eta, "DDIM's eta")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  app.add_option("--seed", r.seed, "the sampler's seed")->check(CLI::Range(0L, 0x7fffffffL))->capture_default_str();
  app.add_option("--noise", r.noise_path, "recorded noise: 'initial' and 'step_0'.. (safetensors)")
      ->check(CLI::ExistingFile);
  app.add_option("--out", r.out_path, "the tracks (JSON)")->required();
  app.add_option("--overlay", r.overlay_path, "the tracks drawn on the initial image (PNG)");
  const std::vector<t2a::cli::Renamed> renamed = {
      {"--weights", "--track-weights"}, {"--steps", "--sampling-steps"}, {"--samples", "--track-samples"}};
  if (const int rc = t2a::cli::parse(app, argc, argv, renamed); rc >= 0) return rc;
  try {
    return run(r);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-predict: %s\n", e.what());
    return 1;
  }
}

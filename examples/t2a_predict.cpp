// t2a-predict: predicts point tracks from an initial and a goal image.
//   t2a-predict --init A.png --goal B.png --weights M.safetensors [--points grid:20|FILE.json]
//               [--sampler ddpm|ddim|dpmpp] [--steps N] [--seed S] [--noise FILE.safetensors] [--samples K]
//               [--eta E] [--spacing S] [--threads T] [--precision fp32|bf16|auto] --out tracks.json
//               [--overlay tracks.png]
// --steps N respaces the 1000 training steps to N ("N" in IDDPM's space_timesteps; defaults: ddpm 250, ddim 50,
// dpmpp 20); --spacing overrides it with any IDDPM spacing string ("ddim50", "10,20,30"). --eta: DDIM's eta (0).
// --points FILE.json: a JSON array of [x, y] pairs in pixels of the initial image (inside it).
// --noise: tensors 'initial' (2H, P) and 'step_0' .. 'step_{N-1}' in sampling order ((K, 2H, P) with --samples K).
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

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace {

struct UsageError : t2a::Error {
  using t2a::Error::Error;
};

const char* kUsage =
    "usage: t2a-predict --init A.png --goal B.png --weights M.safetensors [--points grid:20|FILE.json] "
    "[--sampler ddpm|ddim|dpmpp] [--steps N] [--spacing S] [--eta E] [--seed S] [--noise FILE.safetensors] "
    "[--samples K] [--threads T] [--precision fp32|bf16|auto] "
    "--out tracks.json [--overlay tracks.png]";

long parse_long(const std::string& flag, const std::string& v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || x < lo || x > hi) {
    throw UsageError(flag + ": expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" +
                     v + "'");
  }
  return x;
}

t2a::Points2f load_points(const std::string& spec, t2a::ImageSize size) {
  if (spec.rfind("grid:", 0) == 0) {
    const int g = static_cast<int>(parse_long("--points", spec.substr(5), 2, 200));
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

int run(int argc, char** argv) {
  std::map<std::string, std::string> a;
  const std::vector<std::string> known = {"--init",    "--goal",    "--weights", "--points",  "--sampler",
                                          "--steps",   "--seed",    "--noise",   "--samples", "--out",
                                          "--overlay", "--threads", "--eta",     "--spacing", "--precision"};
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--help" || k == "-h") {
      std::printf("%s\n", kUsage);
      std::exit(0);
    }
    bool ok = false;
    for (const auto& n : known) ok = ok || n == k;
    if (!ok) throw UsageError("unknown option '" + k + "'");
    if (i + 1 >= argc) throw UsageError(k + " needs a value");
    a[k] = argv[++i];
  }
  for (const char* req : {"--init", "--goal", "--weights", "--out"}) {
    if (!a.count(req)) throw UsageError(std::string("missing ") + req);
  }
  t2a::predict::PredictOptions o;
  o.sampler.kind = t2a::diffusion::parse_sampler(a.count("--sampler") ? a["--sampler"] : "ddpm");
  const int default_steps = o.sampler.kind == t2a::diffusion::SamplerKind::kDDPM   ? 250
                            : o.sampler.kind == t2a::diffusion::SamplerKind::kDDIM ? 50
                                                                                   : 20;
  o.sampler.steps = a.count("--steps") ? static_cast<int>(parse_long("--steps", a["--steps"], 1, 1000)) : default_steps;
  if (a.count("--spacing")) o.sampler.spacing = a["--spacing"];
  if (a.count("--eta")) {
    char* end = nullptr;
    o.sampler.eta = std::strtod(a["--eta"].c_str(), &end);
    if (a["--eta"].empty() || *end != '\0' || !(o.sampler.eta >= 0.0 && o.sampler.eta <= 10.0)) {
      throw UsageError("--eta: expected a number in 0..10, got '" + a["--eta"] + "'");
    }
  }
  o.seed = a.count("--seed") ? static_cast<std::uint64_t>(parse_long("--seed", a["--seed"], 0, 0x7fffffffL)) : 0;
  o.samples = a.count("--samples") ? static_cast<int>(parse_long("--samples", a["--samples"], 1, 64)) : 1;
  const int threads = a.count("--threads") ? static_cast<int>(parse_long("--threads", a["--threads"], 0, 256)) : 0;

  const t2a::io::Image init = t2a::io::load_image(a["--init"], 3);
  const t2a::io::Image goal = t2a::io::load_image(a["--goal"], 3);
  const t2a::Points2f query = load_points(a.count("--points") ? a["--points"] : "grid:20", init.size());
  t2a::nn::DiTOptions model_options;
  model_options.num_threads = threads;
  model_options.precision =
      a.count("--precision") ? t2a::nn::parse_precision(a["--precision"]) : t2a::nn::Precision::fp32;
  auto predictor = t2a::predict::TrackPredictor::load(a["--weights"], model_options);
  const int steps = o.sampler.schedule().size();
  if (a.count("--noise")) {
    o.noise = load_noise(a["--noise"], o.samples, steps, 2 * predictor.horizon(), static_cast<int>(query.rows()));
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
    std::ofstream f(a["--out"], std::ios::trunc);
    if (!f) throw t2a::IoError(a["--out"] + ": cannot open for writing");
    f << j.dump() << '\n';
    if (!f) throw t2a::IoError(a["--out"] + ": write failed");
  }
  if (a.count("--overlay")) t2a::io::save_png(t2a::io::draw_tracks(init, samples.front()), a["--overlay"]);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "t2a-predict: %s (see --help)\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-predict: %s\n", e.what());
    return 1;
  }
}

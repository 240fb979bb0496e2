#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <track2act/diffusion/samplers.hpp>
#include <track2act/io/image.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/io/tracks_io.hpp>
#include <track2act/predict/track_predictor.hpp>
#include "predict_test_util.hpp"

#include <nlohmann/json.hpp>

namespace {

using t2a::predict::PredictOptions;
using t2a::predict::TrackPredictor;

PredictOptions options(int steps, std::uint64_t seed = 3) {
  PredictOptions o;
  o.sampler.steps = steps;
  o.seed = seed;
  return o;
}

TrackPredictor& predictor() {
  static TrackPredictor p = TrackPredictor::load(t2a_test::predictor_weights(), 1);
  return p;
}

TEST(TrackPredictor, TracksInInputPixelsReplayableBySeed) {
  const auto init = t2a_test::test_image(160, 120, 50, 60), goal = t2a_test::test_image(100, 80, 70, 30);
  const auto query = t2a::default_query_grid(init.size(), 5);
  auto o = options(10);
  int calls = 0;
  o.progress = [&](int done, int total) {
    EXPECT_EQ(done, ++calls);
    EXPECT_EQ(total, 10);
  };
  const auto a = predictor().predict(init, goal, query, o);
  EXPECT_EQ(calls, 10);
  EXPECT_EQ(a.num_points(), 25);
  EXPECT_EQ(a.horizon(), 8);
  EXPECT_EQ(a.image_size().width, 160);
  EXPECT_EQ(a.image_size().height, 120);
  EXPECT_TRUE(a.all_finite());
  for (int p = 0; p < 25; ++p) {
    EXPECT_EQ(a.x(p, 0), query(p, 0));
    EXPECT_EQ(a.y(p, 0), query(p, 1));
  }
  o.progress = {};
  const auto b = predictor().predict(init, goal, query, o);
  EXPECT_EQ(a.data(), b.data());
  const auto c = predictor().predict(init, goal, query, options(10, 4));
  EXPECT_NE(a.data(), c.data());

  // Several samples per call: sample 0 is the single-sample result.
  o.samples = 2;
  const auto s = predictor().predict_samples(init, goal, query, o);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].data(), a.data());
  EXPECT_NE(s[1].data(), a.data());

  // predict() with several samples returns their per-coordinate median, step 0 still the queries.
  o.samples = 3;
  const auto three = predictor().predict_samples(init, goal, query, o);
  const auto median = predictor().predict(init, goal, query, o);
  EXPECT_EQ(median.data(), t2a::predict::median_tracks(three).data());
  EXPECT_NE(median.data(), a.data());
  for (int p = 0; p < 25; ++p) EXPECT_EQ(median.point(p, 0), a.point(p, 0));
}

TEST(TrackPredictor, BadInputIsRefused) {
  const auto init = t2a_test::test_image(64, 48, 20, 20);
  t2a::Points2f outside(1, 2);
  outside << 70.0f, 10.0f;
  EXPECT_THROW(predictor().predict(init, init, outside, options(2)), t2a::InvalidArgument);
  t2a::io::Image gray(64, 48, 1);
  EXPECT_THROW(predictor().predict(gray, init, options(2)), t2a::InvalidArgument);
  EXPECT_THROW(TrackPredictor::load(std::string(T2A_TEST_DATA_DIR) + "/nn/dit_small.safetensors"), t2a::NotFoundError);
}

// Weights whose metadata says track_steps = displacement: the same network and noise give the same channels, read
// as displacements from the query (scaled) instead of normalised absolute coordinates.
TEST(TrackPredictor, DisplacementStepsAreDecodedFromTheQuery) {
  constexpr float kScale = 8.0f;
  auto disp = TrackPredictor::load(
      t2a_test::predictor_weights_with({{"track_steps", "displacement"}, {"displacement_scale", "8"}},
                                       "displacement.safetensors"),
      1);
  ASSERT_EQ(disp.step_encoding().kind, t2a::predict::StepEncoding::Kind::kDisplacement);
  EXPECT_EQ(disp.step_encoding().displacement_scale, kScale);
  EXPECT_EQ(predictor().step_encoding().kind, t2a::predict::StepEncoding::Kind::kAbsolute);

  const auto init = t2a_test::test_image(160, 120, 50, 60), goal = t2a_test::test_image(160, 120, 90, 40);
  const auto query = t2a::default_query_grid(init.size(), 4);
  const auto a = predictor().predict(init, goal, query, options(4));
  const auto d = disp.predict(init, goal, query, options(4));
  const auto& norm = predictor().normalization();
  const float sx = 128.0f / 160.0f, sy = 128.0f / 120.0f;
  double moved = 0;
  for (int p = 0; p < query.rows(); ++p) {
    EXPECT_EQ(d.x(p, 0), query(p, 0));
    for (int t = 1; t < a.horizon(); ++t) {
      const float vx = norm.normalize(a.x(p, t) * sx), vy = norm.normalize(a.y(p, t) * sy);
      EXPECT_NEAR(d.x(p, t), (query(p, 0) * sx + kScale * vx) / sx, 1e-3) << "point " << p << " step " << t;
      EXPECT_NEAR(d.y(p, t), (query(p, 1) * sy + kScale * vy) / sy, 1e-3) << "point " << p << " step " << t;
      moved += std::abs(d.x(p, t) - a.x(p, t));
    }
  }
  EXPECT_GT(moved, 1.0);  // the two readings differ

  // Bad step metadata, read from a file that holds nothing else (loading whole networks is slow under ASan).
  const auto refused = [](const std::map<std::string, std::string>& m, const char* what) {
    t2a::io::SafeTensorsWriter w;
    for (const auto& [k, v] : m) w.set_metadata(k, v);
    try {
      t2a::predict::StepEncoding::from_metadata(t2a_test::to_file(w, "steps.safetensors"), "steps.safetensors");
      ADD_FAILURE() << what << ": accepted";
    } catch (const t2a::FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  refused({{"track_steps", "relative"}}, "track_steps");
  refused({{"track_steps", "displacement"}}, "displacement_scale");
  refused({{"track_steps", "displacement"}, {"displacement_scale", "-2"}}, "displacement_scale");
  refused({{"track_steps", "displacement"}, {"displacement_scale", "nan"}}, "displacement_scale");
  for (const char* grid : {"two", "0", "65"}) {
    try {
      TrackPredictor::load(t2a_test::predictor_weights_with({{"encoder_pool_grid", grid}}, "grid_bad.safetensors"), 1);
      ADD_FAILURE() << "encoder_pool_grid " << grid << ": loaded";
    } catch (const t2a::FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("encoder_pool_grid"), std::string::npos) << e.what();
    }
  }
  // A pool grid the y_embedder was not trained for: the sizes disagree, by name.
  try {
    TrackPredictor::load(t2a_test::predictor_weights_with({{"encoder_pool_grid", "4"}}, "grid4.safetensors"), 1);
    ADD_FAILURE() << "encoder_pool_grid 4: loaded";
  } catch (const t2a::ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find("y_embedder"), std::string::npos) << e.what();
  }
}

#ifdef T2A_PREDICT_EXE
struct Result {
  int status;
  std::string err;
};

Result run_cli(const std::string& args) {
  const std::string err = t2a_test::temp_dir() + "/stderr.txt";
  const std::string cmd = std::string(T2A_PREDICT_EXE) + " " + args + " 2> " + err;
  const int rc = std::system(cmd.c_str());
  std::ifstream f(err);
  std::stringstream ss;
  ss << f.rdbuf();
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, ss.str()};
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(TrackPredictCli, WritesTracksAndOverlayFromTwoPngs) {
  const std::string d = t2a_test::temp_dir();
  t2a::io::save_png(t2a_test::test_image(160, 120, 50, 60), d + "/a.png");
  t2a::io::save_png(t2a_test::test_image(160, 120, 90, 50), d + "/b.png");
  const std::string common = "--init " + d + "/a.png --goal " + d + "/b.png --track-weights " +
                             t2a_test::predictor_weights() + " --threads 1 --sampling-steps 10 --points grid:5";
  const auto r = run_cli(common + " --seed 5 --out " + d + "/tracks.json --overlay " + d + "/tracks.png");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto tracks = t2a::io::load_tracks_json(d + "/tracks.json");
  EXPECT_EQ(tracks.num_points(), 25);
  EXPECT_EQ(tracks.horizon(), 8);
  EXPECT_EQ(tracks.image_size().width, 160);
  {  // Δ of the tracks against themselves is 1.
    const std::string cmd =
        std::string(T2A_EVAL_TRACKS_EXE) + " " + d + "/tracks.json " + d + "/tracks.json > " + d + "/eval.txt";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream f(d + "/eval.txt");
    std::string first;
    std::getline(f, first);
    EXPECT_EQ(first, "delta 1.000000");
  }
  const auto overlay = t2a::io::load_image(d + "/tracks.png");
  EXPECT_EQ(overlay.width, 160);
  EXPECT_EQ(overlay.height, 120);

  // The library with the same seed gives the same tracks.
  const auto lib = predictor().predict(t2a::io::load_image(d + "/a.png"), t2a::io::load_image(d + "/b.png"),
                                       t2a::default_query_grid({160, 120}, 5), options(10, 5));
  for (std::size_t i = 0; i < lib.data().size(); ++i)
    EXPECT_NEAR(tracks.data()[i], lib.data()[i], 1e-3 * (1 + std::abs(lib.data()[i])));

  // --noise: initial + step_0..step_9; a missing tensor is one clear line.
  t2a::io::SafeTensorsWriter w;
  std::vector<float> v(16 * 25);
  const auto gen = t2a::diffusion::seeded_noise(9, 16, 25);
  gen(0, -1, v.data());
  w.add_f32("initial", {16, 25}, v.data());
  for (int k = 0; k < 9; ++k) {
    gen(0, k, v.data());
    w.add_f32("step_" + std::to_string(k), {16, 25}, v.data());
  }
  w.write(d + "/noise9.safetensors");
  auto bad = run_cli(common + " --noise " + d + "/noise9.safetensors --out " + d + "/t2.json");
  EXPECT_NE(bad.status, 0);
  EXPECT_EQ(lines(bad.err), 1) << bad.err;
  EXPECT_NE(bad.err.find("step_9"), std::string::npos) << bad.err;
  gen(0, 9, v.data());
  w.add_f32("step_9", {16, 25}, v.data());
  w.write(d + "/noise10.safetensors");
  const auto ok = run_cli(common + " --noise " + d + "/noise10.safetensors --out " + d + "/t3.json");
  EXPECT_EQ(ok.status, 0) << ok.err;
  const auto t3 = t2a::io::load_tracks_json(d + "/t3.json");
  const auto seeded = run_cli(common + " --seed 9 --out " + d + "/t4.json");  // the same values via the seed
  EXPECT_EQ(seeded.status, 0);
  EXPECT_EQ(t2a::io::load_tracks_json(d + "/t4.json").data(), t3.data());

  // The few-step samplers, an IDDPM spacing string, several samples.
  const auto ddim = run_cli(common + " --sampler ddim --spacing ddim10 --eta 0.5 --out " + d + "/t5.json");
  EXPECT_EQ(ddim.status, 0) << ddim.err;
  const auto dpm = run_cli(common + " --sampler dpmpp --track-samples 2 --out " + d + "/t6.json");
  ASSERT_EQ(dpm.status, 0) << dpm.err;
  std::ifstream f6(d + "/t6.json");
  const auto j6 = nlohmann::json::parse(f6);
  EXPECT_EQ(j6.at("samples").size(), 2u);
  EXPECT_EQ(j6.at("sampler"), "dpmpp");
  EXPECT_EQ(j6.at("steps"), 10);
}

TEST(TrackPredictCli, BadInputGivesOneLineAndNonZeroExit) {
  const std::string d = t2a_test::temp_dir();
  t2a::io::save_png(t2a_test::test_image(64, 48, 20, 20), d + "/c.png");
  {
    std::ofstream f(d + "/points.json");
    f << "[[10, 10], [70, 10]]";
  }
  {
    std::ofstream f(d + "/notimage.png");
    f << "hello";
  }
  const std::string w = t2a_test::predictor_weights();
  const std::string img = " --goal " + d + "/c.png --out " + d + "/x.json";
  const std::vector<std::string> cases = {
      "--init " + d + "/missing.png" + img + " --track-weights " + w,
      "--init " + d + "/notimage.png" + img + " --track-weights " + w,
      "--init " + d + "/c.png" + img + " --track-weights " + std::string(T2A_TEST_DATA_DIR) +
          "/nn/resnet_ref.safetensors",
      "--init " + d + "/c.png" + img + " --track-weights " + std::string(T2A_TEST_DATA_DIR) +
          "/nn/dit_small.safetensors",
      "--init " + d + "/c.png" + img + " --track-weights " + w + " --points " + d + "/points.json --sampling-steps 2",
      "--init " + d + "/c.png" + img + " --track-weights " + w + " --sampler euler",
      "--init " + d + "/c.png" + img,
  };
  for (const auto& c : cases) {
    const auto r = run_cli(c);
    EXPECT_NE(r.status, 0) << c;
    EXPECT_EQ(lines(r.err), 1) << c << "\n" << r.err;
  }
}

// The files that crashed t2a-predict (fuzz/corpus/image): exit 1 and the error, never a signal.
TEST(TrackPredictCli, ImagesThatCrashedTheDecoderExitWithOneAndSayWhy) {
  const std::string d = t2a_test::temp_dir();
  t2a::io::save_png(t2a_test::test_image(64, 48, 20, 20), d + "/c.png");
  const std::string corpus = T2A_FUZZ_CORPUS_DIR;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {corpus + "/image/pgm-named-png-segfaults-stb.png", "not a PNG or JPEG image (starts with bytes 50 35 35 35)"},
      {corpus + "/image/png-chunk-length-past-end-oom.png", "past the end of the file"},
      {corpus + "/image/jpeg-huffman-table-overruns-stb.jpg", "unreadable JPEG header"},
      {std::string(T2A_TEST_DATA_DIR) + "/io/bomb.png", "inflates past what the image needs"},
  };
  for (const auto& [file, message] : cases) {
    const auto r = run_cli("--init " + file + " --goal " + d + "/c.png --out " + d + "/x.json --track-weights " +
                           t2a_test::predictor_weights());
    EXPECT_EQ(r.status, 1) << file << "\n" << r.err;
    EXPECT_NE(r.err.find(file + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
  }
}
#endif

}  // namespace

namespace {

// Images in, tracks out against the PyTorch pipeline (tools/make_sampler_reference.py, make_pipeline): PIL resize,
// encoder, small DiT, 10 ancestral steps with x0 clipped and recorded noise, tracks in input pixels.
TEST(TrackPredictor, WholePipelineMatchesPyTorch) {
  const auto ref = t2a::io::SafeTensors::open(std::string(T2A_TEST_DATA_DIR) + "/diffusion/pipeline_ref.safetensors");
  const auto image = [&](const std::string& name) {
    const auto& shape = ref.info(name).shape;
    const auto v = ref.to_double(name);
    t2a::io::Image im(static_cast<int>(shape[1]), static_cast<int>(shape[0]), 3);
    for (std::size_t i = 0; i < v.size(); ++i) im.pixels[i] = static_cast<std::uint8_t>(v[i]);
    return im;
  };
  const auto q = ref.to_float("query");
  t2a::Points2f query(static_cast<Eigen::Index>(q.size() / 2), 2);
  for (Eigen::Index p = 0; p < query.rows(); ++p) {
    query(p, 0) = q[static_cast<std::size_t>(2 * p)];
    query(p, 1) = q[static_cast<std::size_t>(2 * p + 1)];
  }
  t2a::diffusion::NoiseTensors nt;
  nt.initial.push_back(ref.to_float("initial"));
  const auto all = ref.to_float("noise");
  const std::size_t n = nt.initial[0].size();
  nt.steps.emplace_back();
  for (std::size_t k = 0; k < 10; ++k) {
    nt.steps[0].emplace_back(all.begin() + static_cast<std::ptrdiff_t>(k * n),
                             all.begin() + static_cast<std::ptrdiff_t>((k + 1) * n));
  }
  PredictOptions o = options(10);
  o.sampler.clip_x0 = true;
  o.noise = t2a::diffusion::tensor_noise(nt, 16, static_cast<int>(query.rows()));
  const auto tracks = predictor().predict(image("initial_image"), image("goal_image"), query, o);
  const auto expected = ref.to_float("tracks");
  ASSERT_EQ(tracks.data().size(), expected.size());
  double worst = 0;
  for (std::size_t i = 0; i < expected.size(); ++i)
    worst = std::max(worst, static_cast<double>(std::abs(tracks.data()[i] - expected[i])));
  std::printf("[ pipeline ] images -> tracks: max |C++ - PyTorch| = %.5f px (96x72 input)\n", worst);
  EXPECT_LT(worst, 0.05);
}

}  // namespace

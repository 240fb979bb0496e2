// t2a-eval-tracks PRED.json GT.json: prints the paper's track metric Δ (mean of δ^x_t over x = 1..10 px and the
// predicted steps) and δ^x per threshold. Bad input: one line on stderr, exit status 1 (2 for usage).
#include <track2act/io/tracks_io.hpp>
#include <track2act/predict/track_metric.hpp>

#include <t2a_cli.hpp>

#include <cstdio>
#include <exception>
#include <string>

int main(int argc, char** argv) {
  CLI::App app{"The paper's track metric: Δ and δ^x per threshold of predicted tracks against the true ones.",
               "t2a-eval-tracks"};
  std::string pred_path, gt_path;
  app.add_option("PRED", pred_path, "the predicted tracks (JSON)")->required()->check(CLI::ExistingFile);
  app.add_option("GT", gt_path, "the true tracks (JSON)")->required()->check(CLI::ExistingFile);
  if (const int rc = t2a::cli::parse(app, argc, argv); rc >= 0) return rc;
  try {
    const auto pred = t2a::io::load_tracks_json(pred_path);
    const auto gt = t2a::io::load_tracks_json(gt_path);
    const auto m = t2a::predict::track_metric(pred, gt);
    std::printf("delta %.6f\n", m.delta);
    for (int x = 1; x <= 10; ++x) std::printf("delta_%dpx %.6f\n", x, m.delta_x[static_cast<std::size_t>(x - 1)]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-eval-tracks: %s\n", e.what());
    return 1;
  }
}

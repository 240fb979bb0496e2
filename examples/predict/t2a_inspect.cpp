// t2a-inspect: lists the tensors and metadata of a safetensors file (for example converted weights),
// or prints a summary of a tracks file (.json). Exits non-zero with one clear line on bad input.
//   t2a-inspect FILE.safetensors [--values N]
//   t2a-inspect TRACKS.json
#include <track2act/io/safetensors.hpp>
#include <track2act/io/tracks_io.hpp>

#include <t2a_cli.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

int inspect_safetensors(const std::string& path, int values) {
  const auto file = t2a::io::SafeTensors::open(path);
  std::size_t elements = 0;
  for (const auto& [key, value] : file.metadata()) std::printf("metadata  %s = %s\n", key.c_str(), value.c_str());
  for (const auto& t : file.tensors()) {
    std::printf("%-48s %-5s %s", t.name.c_str(), t2a::io::dtype_name(t.dtype), t2a::io::shape_string(t.shape).c_str());
    if (values > 0) {
      const auto v = file.to_double(t.name);
      std::printf("  [");
      for (std::size_t i = 0; i < v.size() && i < static_cast<std::size_t>(values); ++i)
        std::printf("%s%.6g", i ? ", " : "", v[i]);
      std::printf("%s]", v.size() > static_cast<std::size_t>(values) ? ", ..." : "");
    }
    std::printf("\n");
    elements += t.num_elements();
  }
  std::printf("%zu tensors, %zu elements\n", file.size(), elements);
  return 0;
}

int inspect_tracks(const std::string& path) {
  const t2a::Tracks tracks = t2a::io::load_tracks_json(path);
  const Eigen::VectorXf moved = t2a::final_displacement(tracks);
  std::printf("%d tracks x %d steps in a %dx%d image; final displacement: mean %.2f px, max %.2f px\n",
              tracks.num_points(), tracks.horizon(), tracks.image_size().width, tracks.image_size().height,
              tracks.num_points() ? moved.mean() : 0.0f, tracks.num_points() ? moved.maxCoeff() : 0.0f);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Lists a safetensors file's tensors (and their first values), or a tracks file's shape.", "t2a-inspect"};
  std::string path;
  int values = 0;
  app.add_option("FILE", path, "FILE.safetensors or TRACKS.json")->required()->check(CLI::ExistingFile);
  app.add_option("--values", values, "print each tensor's first N values")->check(CLI::Range(0, 1000000));
  if (const int rc = t2a::cli::parse(app, argc, argv); rc >= 0) return rc;
  try {
    if (path.size() > 5 && path.substr(path.size() - 5) == ".json") return inspect_tracks(path);
    return inspect_safetensors(path, values);
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-inspect: %s\n", e.what());
    return 1;
  }
}

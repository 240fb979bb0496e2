// Shared by the two consumer projects: uses the track type, the safetensors writer/reader and stb.
#include <track2act/core/tracks.hpp>
#include <track2act/io/image.hpp>
#include <track2act/io/tracks_io.hpp>

#include <cstdio>

int main() {
  const t2a::Points2f grid = t2a::default_query_grid({512, 384});
  t2a::Tracks tracks(static_cast<int>(grid.rows()), 8, {512, 384});
  for (int p = 0; p < tracks.num_points(); ++p)
    for (int t = 0; t < 8; ++t) tracks.set_point(p, t, grid.row(p).transpose());
  t2a::io::SafeTensorsWriter writer;
  t2a::io::add_tracks(writer, tracks);
  const auto back = t2a::io::read_tracks(t2a::io::SafeTensors::from_bytes(writer.serialize()));
  const t2a::io::Image image(4, 4, 3);
  if (back.data() != tracks.data() || image.pixels.size() != 48) return 1;
  std::printf("consumer OK: %d tracks of %d steps\n", back.num_points(), back.horizon());
  return 0;
}

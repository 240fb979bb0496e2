// Drawing point tracks on an image, as in the paper's figures: every track a polyline coloured by
// its query point's height in the image (a rainbow from top to bottom), a dot at the query point.
#pragma once

#include <track2act/core/tracks.hpp>
#include <track2act/io/image.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace t2a::io {

// Rainbow colour for s in [0, 1]: red, yellow, green, cyan, blue.
inline std::array<std::uint8_t, 3> rainbow(double s) {
  s = std::clamp(s, 0.0, 1.0) * 4.0;
  const int k = std::min(static_cast<int>(s), 3);
  const double f = s - k;
  const auto c = [](double v) { return static_cast<std::uint8_t>(std::lround(255.0 * std::clamp(v, 0.0, 1.0))); };
  switch (k) {
    case 0: return {255, c(f), 0};
    case 1: return {c(1 - f), 255, 0};
    case 2: return {0, 255, c(f)};
    default: return {0, c(1 - f), 255};
  }
}

namespace detail {

inline void put(Image& image, int x, int y, const std::array<std::uint8_t, 3>& rgb) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
  for (int c = 0; c < std::min(3, image.channels); ++c) image.at(x, y, c) = rgb[static_cast<size_t>(c)];
}

inline void line(Image& image, Eigen::Vector2f a, Eigen::Vector2f b, const std::array<std::uint8_t, 3>& rgb) {
  const int steps = static_cast<int>(std::ceil(std::max(std::abs(b.x() - a.x()), std::abs(b.y() - a.y())))) + 1;
  if (steps > 4 * (image.width + image.height)) return;  // far outside: nothing useful to draw
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector2f p = a + (b - a) * (static_cast<float>(i) / static_cast<float>(steps));
    put(image, static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())), rgb);
  }
}

}  // namespace detail

// Draws `tracks` (in pixels of `image`'s size; other sizes are rescaled) onto a copy of `image`.
inline Image draw_tracks(const Image& image, const Tracks& tracks) {
  if (image.channels < 3) throw InvalidArgument("draw_tracks: need an RGB image");
  Image out = image;
  const Tracks t = tracks.image_size() == image.size() ? tracks : rescaled(tracks, image.size());
  for (int p = 0; p < t.num_points(); ++p) {
    if (!std::isfinite(t.x(p, 0)) || !std::isfinite(t.y(p, 0))) continue;
    const auto colour = rainbow(t.y(p, 0) / static_cast<float>(image.height));
    for (int s = 1; s < t.horizon(); ++s) {
      if (std::isfinite(t.x(p, s)) && std::isfinite(t.y(p, s)))
        detail::line(out, t.point(p, s - 1), t.point(p, s), colour);
    }
    const int x = static_cast<int>(std::floor(t.x(p, 0))), y = static_cast<int>(std::floor(t.y(p, 0)));
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) detail::put(out, x + dx, y + dy, {255, 255, 255});
    detail::put(out, x, y, colour);
  }
  return out;
}

// Tiles images of equal size into a grid with `columns` columns (a contact sheet); 4 px gaps.
inline Image contact_sheet(const std::vector<Image>& images, int columns) {
  if (images.empty() || columns < 1) throw InvalidArgument("contact_sheet: need images and columns >= 1");
  const int w = images[0].width, h = images[0].height, gap = 4;
  const int rows = (static_cast<int>(images.size()) + columns - 1) / columns;
  Image sheet(columns * (w + gap) + gap, rows * (h + gap) + gap, 3, 255);
  for (size_t i = 0; i < images.size(); ++i) {
    const Image& im = images[i];
    if (im.width != w || im.height != h || im.channels < 3)
      throw InvalidArgument("contact_sheet: images differ in size");
    const int ox = gap + static_cast<int>(i % static_cast<size_t>(columns)) * (w + gap);
    const int oy = gap + static_cast<int>(i / static_cast<size_t>(columns)) * (h + gap);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) sheet.at(ox + x, oy + y, c) = im.at(x, y, c);
  }
  return sheet;
}

}  // namespace t2a::io

// Query points from JSON: an array of [x, y] pairs in pixels of the image they are queried in.
// Every defect is a FormatError naming the file and the entry: not an array, an entry that is not a
// pair of finite numbers, a point outside the image, more points than a model takes.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/types.hpp>
#include <track2act/io/json_fields.hpp>
#include <track2act/io/json_file.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace t2a::io {

// More query points than this is not a track-model input (the reference model takes 400).
constexpr int kMaxQueryPoints = 100000;

// Points inside the image: x in [0, width], y in [0, height] (pixel-centre coordinates, like the tracks).
inline Points2f points_from_json(const nlohmann::json& j, ImageSize image, const std::string& source = "points JSON") {
  if (image.width <= 0 || image.height <= 0) throw InvalidArgument("points_from_json: the image size must be positive");
  const JsonField root(j, source);
  if (!root.is_array() || root.size() == 0) root.fail("expected a non-empty JSON array of [x, y] pairs");
  if (root.size() > static_cast<std::size_t>(kMaxQueryPoints)) {
    root.fail(std::to_string(root.size()) + " points, more than " + std::to_string(kMaxQueryPoints));
  }
  Points2f points(static_cast<Eigen::Index>(root.size()), 2);
  for (std::size_t i = 0; i < root.size(); ++i) {
    const JsonField entry = root[i];
    if (!entry.is_array() || entry.size() != 2) entry.fail("expected an [x, y] pair of numbers");
    const double x = entry[0].number(0.0, image.width), y = entry[1].number(0.0, image.height);
    points(static_cast<Eigen::Index>(i), 0) = static_cast<float>(x);
    points(static_cast<Eigen::Index>(i), 1) = static_cast<float>(y);
  }
  return points;
}

inline Points2f load_points_json(const std::string& path, ImageSize image) {
  return points_from_json(read_json_file(path), image, path);
}

}  // namespace t2a::io

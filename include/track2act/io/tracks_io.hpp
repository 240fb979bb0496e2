// Tracks to and from JSON (readable from any language) and safetensors.
// JSON: {"format": "track2act.tracks", "version": 1, "image_size": {"width": W, "height": H},
//        "tracks": P lists of H [x, y] pairs in pixels, "visibility": P lists of H booleans (optional)}.
// Safetensors: "tracks" F32 (P, H, 2), optional "visibility" U8 (P, H), metadata image_width/height.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/io/json_fields.hpp>
#include <track2act/io/json_file.hpp>
#include <track2act/io/safetensors.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

namespace t2a::io {

inline nlohmann::json tracks_to_json(const Tracks& tracks) {
  nlohmann::json points = nlohmann::json::array();
  for (int p = 0; p < tracks.num_points(); ++p) {
    nlohmann::json steps = nlohmann::json::array();
    for (int t = 0; t < tracks.horizon(); ++t) steps.push_back({tracks.x(p, t), tracks.y(p, t)});
    points.push_back(std::move(steps));
  }
  nlohmann::json j = {{"format", "track2act.tracks"},
                      {"version", 1},
                      {"image_size", {{"width", tracks.image_size().width}, {"height", tracks.image_size().height}}},
                      {"tracks", std::move(points)}};
  if (tracks.has_visibility()) {
    nlohmann::json vis = nlohmann::json::array();
    for (int p = 0; p < tracks.num_points(); ++p) {
      nlohmann::json steps = nlohmann::json::array();
      for (int t = 0; t < tracks.horizon(); ++t) steps.push_back(tracks.visible(p, t));
      vis.push_back(std::move(steps));
    }
    j["visibility"] = std::move(vis);
  }
  return j;
}

// Reads tracks written by tracks_to_json (or by hand: "format" and "version" are optional).
// Every defect is a FormatError that names the offending field and index; `source` names the input.
inline Tracks tracks_from_json(const nlohmann::json& json, const std::string& source = "tracks JSON") {
  const JsonField j(json, source);
  if (!j.is_object()) j.fail("not a JSON object");
  if (j.has("format") && j["format"].string() != "track2act.tracks") j["format"].fail("is not \"track2act.tracks\"");
  const JsonField size_json = j["image_size"].expect_object();
  const ImageSize size{static_cast<int>(size_json["width"].integer(1, 1 << 20)),
                       static_cast<int>(size_json["height"].integer(1, 1 << 20))};
  const JsonField points = j["tracks"].expect_array();
  const int P = static_cast<int>(points.size());
  if (P > 0 && (!points[0].is_array() || points[0].size() == 0)) points[0].fail("must be a non-empty array of steps");
  const int H = P > 0 ? static_cast<int>(points[0].size()) : 1;
  Tracks tracks(P, H, size);
  for (int p = 0; p < P; ++p) {
    const JsonField steps = points[static_cast<size_t>(p)];
    if (!steps.is_array() || static_cast<int>(steps.size()) != H) {
      steps.fail("must hold " + std::to_string(H) + " steps like tracks[0]");
    }
    for (int t = 0; t < H; ++t) {
      const JsonField xy = steps[static_cast<size_t>(t)];
      if (!xy.is_array() || xy.size() != 2) xy.fail("is not an [x, y] pair of numbers");
      tracks.x(p, t) = static_cast<float>(xy[0].number());
      tracks.y(p, t) = static_cast<float>(xy[1].number());
      if (!std::isfinite(tracks.x(p, t)) || !std::isfinite(tracks.y(p, t))) xy.fail("is not finite in float");
    }
  }
  if (j.has("visibility")) {
    const JsonField vis = j["visibility"];
    if (!vis.is_array() || static_cast<int>(vis.size()) != P) vis.fail("must hold one list per track");
    for (int p = 0; p < P; ++p) {
      const JsonField steps = vis[static_cast<size_t>(p)];
      if (!steps.is_array() || static_cast<int>(steps.size()) != H) {
        steps.fail("must hold " + std::to_string(H) + " booleans");
      }
      for (int t = 0; t < H; ++t) tracks.set_visible(p, t, steps[static_cast<size_t>(t)].boolean());
    }
  }
  return tracks;
}

inline void save_tracks_json(const Tracks& tracks, const std::string& path) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw IoError(path + ": cannot open for writing");
  f << tracks_to_json(tracks).dump() << '\n';
  if (!f) throw IoError(path + ": write failed");
}

inline Tracks load_tracks_json(const std::string& path) { return tracks_from_json(read_json_file(path), path); }

// Adds "<prefix>tracks" (and "<prefix>visibility") to a writer, with the image size as metadata.
inline void add_tracks(SafeTensorsWriter& writer, const Tracks& tracks, const std::string& prefix = "") {
  const std::int64_t P = tracks.num_points(), H = tracks.horizon();
  writer.add_f32(prefix + "tracks", {P, H, 2}, tracks.data().data());
  if (tracks.has_visibility()) {
    writer.add(prefix + "visibility", Dtype::kU8, {P, H}, tracks.visibility().data(), tracks.visibility().size());
  }
  writer.set_metadata(prefix + "image_width", std::to_string(tracks.image_size().width));
  writer.set_metadata(prefix + "image_height", std::to_string(tracks.image_size().height));
}

inline Tracks read_tracks(const SafeTensors& file, const std::string& prefix = "") {
  const TensorInfo& info = file.info(prefix + "tracks");
  if (info.shape.size() != 3 || info.shape[2] != 2 || info.shape[1] < 1) {
    throw ShapeError(file.source() + ": tensor '" + info.name + "' has shape " + shape_string(info.shape) +
                     ", expected (P, H, 2)");
  }
  auto dimension = [&](const std::string& key) {
    const std::string text = file.metadata_or(prefix + key, "");
    try {
      std::size_t used = 0;
      const int v = std::stoi(text, &used);
      if (used == text.size() && v > 0) return v;
    } catch (const std::exception&) {
    }
    throw FormatError(file.source() + ": metadata '" + prefix + key + "' must be a positive integer, got '" + text +
                      "'");
  };
  Tracks tracks(static_cast<int>(info.shape[0]), static_cast<int>(info.shape[1]),
                ImageSize{dimension("image_width"), dimension("image_height")});
  file.read_float(info.name, tracks.data().data(), tracks.data().size());
  if (file.contains(prefix + "visibility")) {
    file.expect_shape(prefix + "visibility", {info.shape[0], info.shape[1]});
    std::vector<std::uint8_t> vis;
    for (auto v : file.to_int64(prefix + "visibility")) vis.push_back(v != 0 ? 1 : 0);
    tracks.set_visibility(std::move(vis));
  }
  return tracks;
}

}  // namespace t2a::io

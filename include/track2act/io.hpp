// track2act io: safetensors, PNG / JPEG images, tracks and points files, typed JSON, overlays (nlohmann-json, stb,
// libjpeg-turbo).
#pragma once

#include <track2act/io/image.hpp>
#include <track2act/io/json_fields.hpp>
#include <track2act/io/json_file.hpp>
#include <track2act/io/mapped_file.hpp>
#include <track2act/io/overlay.hpp>
#include <track2act/io/points_io.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/io/tracks_io.hpp>

// track2act core: Tracks and the model's track layout, image sizes, errors, the thread pool (Eigen only).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/core/random.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/tool_frame.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/core/types.hpp>

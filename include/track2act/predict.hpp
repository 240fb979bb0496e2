// track2act predict: TrackPredictor (images and query points in, tracks out), query points, the track metric.
#pragma once

#include <track2act/predict/dit_denoiser.hpp>
#include <track2act/predict/endpoint_refinement.hpp>
#include <track2act/predict/query_points.hpp>
#include <track2act/predict/region_refinement.hpp>
#include <track2act/predict/resize.hpp>
#include <track2act/predict/track_metric.hpp>
#include <track2act/predict/track_predictor.hpp>

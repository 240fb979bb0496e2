// The track model on its own, scored on the evaluation episodes (t2a-eval --delta): the paper's Δ of predicted
// tracks against the simulator's exact ones, next to two baselines, per generalisation level.
//   no motion      every point stays at its query point (what a model that learned nothing about the goal gives)
//   linear to GT   a straight line at constant speed from the query point to its true final position: knows the
//                  answer's end point and misses only the path's shape, an upper-bound reference
// Episodes are exactly t2a-eval's (task, seed k -> the same jittered start, goal image and 20x20 query grid as
// run_episode); Δ is computed in the 128x128 pixels the model works in. "Moving" points are those whose true
// final position is at least kMovingPx from their query point: on a 400-point grid most points are static
// background, which every method gets right, so Δ over the moving points is the informative column.
#pragma once

#include "episode.hpp"

#include <track2act/predict/track_metric.hpp>

#include <vector>

namespace t2a::sim {

constexpr float kMovingPx = 2.0f;  // 128-px pixels

struct TrackEvalSample {
  io::Image start_rgb, goal_rgb;
  Points2f query;       // the default grid in the camera image's pixels (what run_episode queries)
  Tracks ground_truth;  // 128x128 pixels
};

// The start and goal images and exact tracks of one evaluation episode (as run_episode sets it up).
// `variation` overrides the task's own, factor by factor (EpisodeConfig::variation).
inline TrackEvalSample track_eval_sample(const TaskSpec& task_in, unsigned seed, double position_jitter,
                                         int horizon = 8, const Variation& extra = {}) {
  const Variation variation = task_in.variation.overridden_by(extra);
  const TaskSpec task = varied_task(jittered(task_in, seed, position_jitter, 0.0), variation, seed);
  SimWorld world(task.scene);
  CameraSensor sensor(variation, seed);
  const EpisodeStart start = prepare_episode(world, task, horizon, variation, seed, &sensor);
  const auto& states = start.states;
  TrackEvalSample s;
  s.goal_rgb = start.goal_rgb;
  s.start_rgb = world.render().rgb;
  sensor.colour(s.start_rgb);
  s.query = default_query_grid(s.start_rgb.size());
  s.ground_truth = rescaled(world.ground_truth_tracks(s.query, states), {128, 128});
  return s;
}

// Every step at the query point.
inline Tracks no_motion_tracks(const Tracks& truth) {
  Tracks out(truth.num_points(), truth.horizon(), truth.image_size());
  for (int p = 0; p < truth.num_points(); ++p)
    for (int t = 0; t < truth.horizon(); ++t) out.set_point(p, t, truth.point(p, 0));
  return out;
}

// Constant speed on the straight line from the query point to the true final position.
inline Tracks linear_to_final_tracks(const Tracks& truth) {
  Tracks out(truth.num_points(), truth.horizon(), truth.image_size());
  const int last = truth.horizon() - 1;
  for (int p = 0; p < truth.num_points(); ++p) {
    for (int t = 0; t < truth.horizon(); ++t) {
      const float s = static_cast<float>(t) / static_cast<float>(last);
      out.set_point(p, t, (1.0f - s) * truth.point(p, 0) + s * truth.point(p, last));
    }
  }
  return out;
}

// Indices of the points whose true final position is at least `min_px` from their query point.
inline std::vector<int> moving_points(const Tracks& truth, float min_px = kMovingPx) {
  const Eigen::VectorXf d = final_displacement(truth);
  std::vector<int> idx;
  for (int p = 0; p < truth.num_points(); ++p)
    if (d[p] >= min_px) idx.push_back(p);
  return idx;
}

// The tracks of the listed points only.
inline Tracks select_points(const Tracks& tracks, const std::vector<int>& idx) {
  Tracks out(static_cast<int>(idx.size()), tracks.horizon(), tracks.image_size());
  for (size_t i = 0; i < idx.size(); ++i)
    for (int t = 0; t < tracks.horizon(); ++t) out.set_point(static_cast<int>(i), t, tracks.point(idx[i], t));
  return out;
}

struct DeltaScore {
  double all = 0.0;     // Δ over every grid point
  double moving = 0.0;  // Δ over the moving points (0 points: not counted, see `has_moving`)
  bool has_moving = false;
};

// track_metric rescales a prediction in another image size (the camera's) to the ground truth's 128 px.
inline DeltaScore delta_score(const Tracks& predicted, const Tracks& truth) {
  DeltaScore s;
  s.all = predict::track_metric(predicted, truth).delta;
  const auto idx = moving_points(truth);
  if (!idx.empty()) {
    s.moving = predict::track_metric(select_points(predicted, idx), select_points(truth, idx)).delta;
    s.has_moving = true;
  }
  return s;
}

}  // namespace t2a::sim

// Algorithm 1 on 400 tracks (the default 20x20 grid, 8 steps, 30% outlier tracks, a second rigid group,
// 1 px noise) from the synthetic scene of the tests: each stage alone and the whole, one thread.
//   bench_motion [--benchmark_repetitions=5]
#include <motion/synthetic_scene.hpp>

#include <track2act/geometry/rigid_transforms.hpp>
#include <track2act/geometry/trajectory.hpp>
#include <track2act/geometry/trajectory_smoothing.hpp>

#include <benchmark/benchmark.h>

namespace {

const t2a::test::SyntheticScene& scene() {
  static const t2a::test::SyntheticScene s = [] {
    t2a::test::SceneOptions o;
    o.grid = 20;
    o.motion = t2a::test::Motion::kDoorSwing;
    return t2a::test::make_scene(o);
  }();
  return s;
}

void BM_RigidTransforms(benchmark::State& state) {  // filter + back-projection + groups + per-step PnP
  const auto& s = scene();
  for (auto _ : state)
    benchmark::DoNotOptimize(t2a::geometry::rigid_transforms_from_tracks(s.tracks, s.depth, s.camera));
}

void BM_Smoothing(benchmark::State& state) {
  const auto& s = scene();
  const auto rigid = t2a::geometry::rigid_transforms_from_tracks(s.tracks, s.depth, s.camera);
  for (auto _ : state) benchmark::DoNotOptimize(t2a::geometry::smooth_rigid_transforms(rigid, s.tracks, s.camera));
  state.counters["object_points"] = static_cast<double>(rigid.object_points.size());
}

void BM_ResampleTo50(benchmark::State& state) {
  const auto& s = scene();
  const auto rigid = t2a::geometry::rigid_transforms_from_tracks(s.tracks, s.depth, s.camera);
  const auto poses = rigid.poses();
  for (auto _ : state) benchmark::DoNotOptimize(t2a::geometry::resample_trajectory(poses, 50));
}

void BM_Algorithm1EndToEnd(benchmark::State& state) {
  const auto& s = scene();
  double rot = 0, trans = 0;
  for (auto _ : state) {
    const auto rigid = t2a::geometry::rigid_transforms_from_tracks(s.tracks, s.depth, s.camera);
    const auto smooth = t2a::geometry::smooth_rigid_transforms(rigid, s.tracks, s.camera);
    const auto fifty = t2a::geometry::resample_trajectory(smooth.poses, 50);
    benchmark::DoNotOptimize(fifty);
    rot = t2a::test::rotation_error_deg(smooth.poses.back(), s.truth.back());
    trans = t2a::test::translation_error(smooth.poses.back(), s.truth.back());
  }
  state.counters["final_rot_err_deg"] = rot;
  state.counters["final_trans_err_m"] = trans;
}

}  // namespace

BENCHMARK(BM_RigidTransforms)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Smoothing)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ResampleTo50)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Algorithm1EndToEnd)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();

// predict/goal_alignment.hpp on a ray-cast scene: a tilted textured ground plane, a box standing still and a box
// that moves, seen by a start camera and by a goal camera moved by a known rigid motion. The motion is recovered,
// the aligned goal matches the start wherever the scene stood still (with the parallax of the boxes), the moved box
// stays where the goal shows it, and where nothing supports a camera motion the goal comes back unchanged.
#include <track2act/predict/goal_alignment.hpp>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

namespace goal_alignment_test {

using t2a::io::Image;
using t2a::predict::align_goal_to_start;
using t2a::predict::GoalAlignmentOptions;
using Depth = t2a::io::BasicImage<float>;

constexpr int kSize = 160;
const t2a::geometry::PinholeCamera kCamera(170.0, 170.0, 0.5 * kSize, 0.5 * kSize);

struct Box {
  Eigen::Vector3d lo, hi;
};

struct SceneSpec {
  bool textured_ground = true;
  Eigen::Vector3d moved_box_shift{0.0, 0.0, 0.0};  // the moving box's offset in this image
  double gain = 1.0;                               // exposure
};

// A quasi-periodic colour texture of the 3D point (wavelengths of 3..6 cm: 6..13 px at 0.8 m).
Eigen::Vector3d texture(const Eigen::Vector3d& X, int surface) {
  static const std::vector<Eigen::Vector4d> waves = [] {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0), k(2.0 * M_PI / 0.06, 2.0 * M_PI / 0.03);
    std::vector<Eigen::Vector4d> w;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized() * k(rng);
      w.emplace_back(d.x(), d.y(), d.z(), u(rng) * M_PI);
    }
    return w;
  }();
  Eigen::Vector3d c(110.0 + 25.0 * surface, 100.0, 120.0 - 20.0 * surface);
  for (size_t i = 0; i < waves.size(); ++i) {
    const double s = std::sin(waves[i].head<3>().dot(X) + waves[i].w() + surface);
    c[static_cast<int>(i % 3)] += 28.0 * s;
  }
  return c;
}

// Ray-box intersection (slabs): the entry distance, or nothing.
std::optional<double> hit_box(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    const double a = (b.lo[i] - o[i]) / d[i], c = (b.hi[i] - o[i]) / d[i];
    t0 = std::max(t0, std::min(a, c)), t1 = std::min(t1, std::max(a, c));
  }
  if (t0 > t1) return std::nullopt;
  return t0;
}

// The scene from a camera at `pose` (X_cam = R X + t, X in the start camera's frame): colour and depth (z).
void render(const t2a::geometry::Se3d& pose, const SceneSpec& spec, Image& rgb, Depth& depth) {
  rgb = Image(kSize, kSize, 3);
  depth = Depth(kSize, kSize, 1);
  const Eigen::Matrix3d Rt = pose.rotation().transpose();
  const Eigen::Vector3d origin = -Rt * pose.translation();
  // The ground: a plane through (0, 0, 0.8) tilted by 35 degrees about x (the image's bottom is nearer).
  const Eigen::Vector3d n(0.0, -std::sin(35.0 * M_PI / 180.0), -std::cos(35.0 * M_PI / 180.0));
  const double plane = n.dot(Eigen::Vector3d(0.0, 0.0, 0.8));
  const Box still{{-0.16, 0.02, 0.66}, {-0.10, 0.08, 0.72}};
  const Box moving{Eigen::Vector3d(0.04, -0.02, 0.72) + spec.moved_box_shift,
                   Eigen::Vector3d(0.10, 0.04, 0.78) + spec.moved_box_shift};
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const Eigen::Vector2d xn = kCamera.normalize(Eigen::Vector2d(x + 0.5, y + 0.5));
      const Eigen::Vector3d d = Rt * Eigen::Vector3d(xn.x(), xn.y(), 1.0);
      double best = (plane - n.dot(origin)) / n.dot(d);
      int surface = 0;
      if (const auto t = hit_box(still, origin, d); t && *t < best) best = *t, surface = 1;
      if (const auto t = hit_box(moving, origin, d); t && *t < best) best = *t, surface = 2;
      const Eigen::Vector3d X = origin + best * d;
      // the moving box's texture rides with it
      const Eigen::Vector3d c = surface == 0 && !spec.textured_ground
                                    ? Eigen::Vector3d(120, 110, 100)
                                    : texture(surface == 2 ? Eigen::Vector3d(X - spec.moved_box_shift) : X, surface);
      for (int ch = 0; ch < 3; ++ch)
        rgb.at(x, y, ch) = static_cast<std::uint8_t>(std::clamp(std::lround(spec.gain * c[ch]), 0L, 255L));
      depth.at(x, y) = static_cast<float>((pose * X).z());
    }
  }
}

t2a::geometry::Se3d camera_motion(double degrees, const Eigen::Vector3d& shift) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  return t2a::geometry::Se3d(R, shift);
}

// Mean absolute difference over the pixels of `mask` (all channels).
double mean_difference(const Image& a, const Image& b, const std::vector<char>& mask) {
  double total = 0.0;
  long n = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      if (!mask[static_cast<size_t>(y) * kSize + x]) continue;
      for (int c = 0; c < 3; ++c) total += std::abs(a.at(x, y, c) - b.at(x, y, c));
      n += 3;
    }
  return total / static_cast<double>(n);
}

// The still scene: start pixels that are ground or the still box in both images (the moving box's start and goal
// places left out, and a 12-px border that the moved camera may not see).
std::vector<char> still_mask(const Eigen::Vector3d& shift) {
  SceneSpec with_box, goal_box;
  goal_box.moved_box_shift = shift;
  Image a, b;
  Depth da, db, empty;
  render(t2a::geometry::Se3d(), with_box, a, da);
  render(t2a::geometry::Se3d(), goal_box, b, db);
  // where the moving box stands in either image, the depths differ from the scene without it
  SceneSpec far;
  far.moved_box_shift = Eigen::Vector3d(10.0, 0.0, 0.0);
  Image c;
  render(t2a::geometry::Se3d(), far, c, empty);
  std::vector<char> mask(static_cast<size_t>(kSize) * kSize, 0);
  for (int y = 12; y < kSize - 12; ++y)
    for (int x = 12; x < kSize - 12; ++x) {
      const bool box_a = std::abs(da.at(x, y) - empty.at(x, y)) > 1e-6,
                 box_b = std::abs(db.at(x, y) - empty.at(x, y)) > 1e-6;
      mask[static_cast<size_t>(y) * kSize + x] = !box_a && !box_b;
    }
  return mask;
}

const Eigen::Vector3d kBoxShift(0.05, 0.0, 0.0);
// The recovered rotation: 0.15 degrees is 0.45 px at the image's edge (the first case measures 0.02 with g++, the
// exposure case 0.08 with clang under the sanitizers).
constexpr double kMaxRotationErrorDeg = 0.15;

// The scene from the start camera (colour and depth) and, with the moving box moved by kBoxShift, from a camera at
// `motion` with the exposure `gain`.
struct ImagePair {
  Image start, goal;
  Depth depth;
};
ImagePair moved_camera_pair(const t2a::geometry::Se3d& motion, double gain = 1.0) {
  ImagePair pair;
  Depth goal_depth;
  render(t2a::geometry::Se3d(), {}, pair.start, pair.depth);
  SceneSpec at_goal;
  at_goal.moved_box_shift = kBoxShift;
  at_goal.gain = gain;
  render(motion, at_goal, pair.goal, goal_depth);
  return pair;
}

TEST(GoalAlignment, RecoversTheCameraMotionAndRegistersTheStillScene) {
  const t2a::geometry::Se3d motion = camera_motion(2.0, Eigen::Vector3d(0.015, -0.008, 0.01));
  const auto [start, goal, depth] = moved_camera_pair(motion);

  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  ASSERT_TRUE(a.report.applied) << a.report.message;
  EXPECT_TRUE(a.report.measured);
  const Eigen::Matrix3d dR = a.report.start_to_goal.rotation() * motion.rotation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(dR).angle() * 180.0 / M_PI, kMaxRotationErrorDeg);
  EXPECT_LT((a.report.start_to_goal.translation() - motion.translation()).norm(), 0.002);
  EXPECT_GT(a.report.shift_px, 5.0);
  EXPECT_GE(a.report.cells, 10);

  const std::vector<char> still = still_mask(kBoxShift);
  const double before = mean_difference(start, goal, still), after = mean_difference(start, a.goal, still);
  EXPECT_GT(before, 15.0);
  EXPECT_LT(after, 3.0) << "before " << before;

  // The moved box is where the goal shows it: the aligned goal equals a goal rendered from the start camera there.
  Image goal_from_start;
  Depth unused;
  SceneSpec at_goal;
  at_goal.moved_box_shift = kBoxShift;
  render(t2a::geometry::Se3d(), at_goal, goal_from_start, unused);
  std::vector<char> interior(static_cast<size_t>(kSize) * kSize, 0);
  for (int y = 12; y < kSize - 12; ++y)
    for (int x = 12; x < kSize - 12; ++x) interior[static_cast<size_t>(y) * kSize + x] = 1;
  EXPECT_LT(mean_difference(goal_from_start, a.goal, interior), 4.0);
}

TEST(GoalAlignment, TheMapSaysWhereEachAlignedPixelCameFrom) {
  const t2a::geometry::Se3d motion = camera_motion(2.0, Eigen::Vector3d(0.015, -0.008, 0.01));
  const auto [start, goal, depth] = moved_camera_pair(motion);
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  ASSERT_TRUE(a.report.applied) << a.report.message;
  ASSERT_EQ(a.map.goal_pixels.size(), static_cast<size_t>(kSize) * kSize);
  int checked = 0;
  for (int y = 12; y < kSize - 12; y += 7) {
    for (int x = 12; x < kSize - 12; x += 5) {
      const Eigen::Vector2d u = a.map.goal_pixel(Eigen::Vector2d(x + 0.5, y + 0.5));
      ASSERT_TRUE(u.allFinite()) << x << ", " << y;
      for (int c = 0; c < 3; ++c) {
        double v = 0.0;
        ASSERT_TRUE(t2a::predict::detail::sample_bilinear(goal, u.x(), u.y(), c, v));
        EXPECT_NEAR(a.goal.at(x, y, c), v, 0.5) << x << ", " << y;
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
  EXPECT_FALSE(a.map.goal_pixel(Eigen::Vector2d(-1.0, 5.0)).allFinite());
  // Nothing applied: no map.
  EXPECT_TRUE(align_goal_to_start(start, depth, kCamera, start).map.empty());
}

// A start camera over a plane at z = 0.8 m and a goal camera moved by 2 cm and 1.5 degrees: the aligned goal maps
// every start pixel through the plane's depth. A point 20 cm above the plane at the goal is shown by the aligned
// goal 1.4 px from where the start camera sees it; moved_point_in_start_view puts it back.
TEST(GoalAlignment, AMovedPointAboveTheStartsDepthIsPutWhereTheStartCameraSeesIt) {
  const t2a::geometry::Se3d motion = camera_motion(1.5, Eigen::Vector3d(0.02, 0.005, 0.0));
  t2a::predict::GoalAlignment a;
  a.report.applied = true;
  a.report.start_to_goal = motion;
  a.map.width = a.map.height = kSize;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      const Eigen::Vector2d xn = kCamera.normalize(Eigen::Vector2d(x + 0.5, y + 0.5));
      a.map.goal_pixels.push_back(
          kCamera.project(Eigen::Vector3d(motion * (0.8 * Eigen::Vector3d(xn.x(), xn.y(), 1.0)))).cast<float>());
    }
  // Where the aligned goal shows a goal-camera pixel: the map inverted by fixed-point steps (it is near a shift).
  auto aligned_of = [&](const Eigen::Vector2d& goal_pixel) {
    Eigen::Vector2d p = goal_pixel;
    for (int i = 0; i < 50; ++i) p += goal_pixel - a.map.goal_pixel(p);
    return p;
  };
  double largest_parallax = 0.0;
  for (const Eigen::Vector3d& at_goal :
       {Eigen::Vector3d(0.05, -0.03, 0.6), Eigen::Vector3d(-0.08, 0.06, 0.62), Eigen::Vector3d(0.0, 0.0, 0.8)}) {
    const Eigen::Vector2d truth = kCamera.project(at_goal);
    const Eigen::Vector2d shown = aligned_of(kCamera.project(Eigen::Vector3d(motion * at_goal)));
    const Eigen::Vector2d put = t2a::predict::moved_point_in_start_view(a, kCamera, shown, at_goal);
    EXPECT_LT((put - truth).norm(), 0.02) << at_goal.transpose();
    largest_parallax = std::max(largest_parallax, (shown - truth).norm());
    if (at_goal.z() == 0.8) {
      EXPECT_LT((shown - truth).norm(), 0.02);  // on the plane: no parallax
    }
  }
  EXPECT_GT(largest_parallax, 1.0);
  EXPECT_FALSE(
      t2a::predict::moved_point_in_start_view(a, kCamera, Eigen::Vector2d(-5.0, 3.0), Eigen::Vector3d(0.0, 0.0, 0.6))
          .allFinite());
}

TEST(GoalAlignment, AStillCameraLeavesTheGoalAsItIs) {
  const auto [start, goal, depth] = moved_camera_pair(t2a::geometry::Se3d());
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  EXPECT_TRUE(a.report.measured) << a.report.message;
  EXPECT_FALSE(a.report.applied);
  EXPECT_LT(a.report.shift_px, 0.1);
  EXPECT_EQ(a.goal.pixels, goal.pixels);
}

TEST(GoalAlignment, AnExposureChangeDoesNotHideTheMotion) {
  const t2a::geometry::Se3d motion = camera_motion(-1.5, Eigen::Vector3d(-0.01, 0.01, 0.0));
  const auto [start, goal, depth] = moved_camera_pair(motion, 1.15);
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  ASSERT_TRUE(a.report.applied) << a.report.message;
  const Eigen::Matrix3d dR = a.report.start_to_goal.rotation() * motion.rotation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(dR).angle() * 180.0 / M_PI, kMaxRotationErrorDeg);
  EXPECT_LT((a.report.start_to_goal.translation() - motion.translation()).norm(), 0.002);
}

TEST(GoalAlignment, DepthHolesAreFilledOrTakeTheSceneDepth) {
  const t2a::geometry::Se3d motion = camera_motion(1.5, Eigen::Vector3d(0.012, 0.0, -0.01));
  auto [start, goal, depth] = moved_camera_pair(motion);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (float& d : depth.pixels)
    if (u(rng) < 0.3) d = 0.0f;  // 30 % of the readings missing
  for (int y = 100; y < 130; ++y)
    for (int x = 20; x < 60; ++x) depth.at(x, y) = 0.0f;  // and a region with none (the median depth serves)
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  ASSERT_TRUE(a.report.applied) << a.report.message;
  EXPECT_LT((a.report.start_to_goal.translation() - motion.translation()).norm(), 0.003);
  EXPECT_LT(mean_difference(start, a.goal, still_mask(kBoxShift)), 4.0);
}

TEST(GoalAlignment, DepthInMillimetresGivesTheSameMotion) {
  const t2a::geometry::Se3d motion = camera_motion(2.0, Eigen::Vector3d(0.015, -0.008, 0.01));
  const auto [start, goal, depth] = moved_camera_pair(motion);
  t2a::io::Image16 millimetres(kSize, kSize, 1);
  for (size_t i = 0; i < depth.pixels.size(); ++i)
    millimetres.pixels[i] = static_cast<std::uint16_t>(std::lround(1000.0 * depth.pixels[i]));
  GoalAlignmentOptions mm;
  mm.metres_per_unit = 0.001;
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  const auto b = align_goal_to_start(start, millimetres, kCamera, goal, mm);
  ASSERT_TRUE(a.report.applied && b.report.applied) << a.report.message << " / " << b.report.message;
  EXPECT_LT((a.report.start_to_goal.translation() - b.report.start_to_goal.translation()).norm(), 5e-4);
  // Read as metres, millimetres are out of range: no depth, no motion.
  EXPECT_FALSE(align_goal_to_start(start, millimetres, kCamera, goal).report.measured);
}

TEST(GoalAlignment, AMovedObjectOnAFlatSceneIsNotTakenForTheCamera) {
  // Only the boxes are textured: what matches is mostly the moved box, whose motion is not the camera's.
  SceneSpec flat;
  flat.textured_ground = false;
  SceneSpec at_goal = flat;
  at_goal.moved_box_shift = Eigen::Vector3d(0.05, 0.03, 0.0);
  Image start, goal;
  Depth depth, goal_depth;
  render(t2a::geometry::Se3d(), flat, start, depth);
  render(t2a::geometry::Se3d(), at_goal, goal, goal_depth);
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  EXPECT_FALSE(a.report.applied) << a.report.message;
  EXPECT_EQ(a.goal.pixels, goal.pixels);
  EXPECT_NE(a.report.message.find("used as it is"), std::string::npos) << a.report.message;
  // With the bar on the number of matches lowered, the box's matches do agree on a motion; the inliers then cover
  // too few cells of the image for it to be the camera's.
  GoalAlignmentOptions lenient;
  lenient.min_inliers = 10;
  const auto b = align_goal_to_start(start, depth, kCamera, goal, lenient);
  EXPECT_FALSE(b.report.applied) << b.report.message;
  EXPECT_NE(b.report.message.find("no motion of the whole view"), std::string::npos) << b.report.message;
  EXPECT_EQ(b.goal.pixels, goal.pixels);
}

TEST(GoalAlignment, AFlatImageIsNoMotionAndNoError) {
  const Image start(kSize, kSize, 3, 128), goal(kSize, kSize, 3, 130);
  const Depth depth(kSize, kSize, 1, 0.8f);
  const auto a = align_goal_to_start(start, depth, kCamera, goal);
  EXPECT_FALSE(a.report.measured);
  EXPECT_FALSE(a.report.applied);
  EXPECT_NE(a.report.message.find("too few textured matches"), std::string::npos) << a.report.message;
  EXPECT_EQ(a.goal.pixels, goal.pixels);
}

TEST(GoalAlignment, RefusesMismatchedImagesAndBadOptionsByName) {
  const Image start(kSize, kSize, 3, 128), small(kSize / 2, kSize, 3, 128);
  const Depth depth(kSize, kSize, 1, 0.8f), small_depth(kSize, kSize / 2, 1, 0.8f);
  EXPECT_THROW(align_goal_to_start(start, depth, kCamera, small), t2a::InvalidArgument);
  EXPECT_THROW(align_goal_to_start(start, small_depth, kCamera, start), t2a::InvalidArgument);
  EXPECT_THROW(align_goal_to_start(start, depth, t2a::geometry::PinholeCamera(0.0, 1.0, 0.0, 0.0), start),
               t2a::InvalidArgument);
  GoalAlignmentOptions o;
  o.min_inliers = 2;
  try {
    align_goal_to_start(start, depth, kCamera, start, o);
    ADD_FAILURE() << "min_inliers 2 accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("min_inliers >= 6"), std::string::npos);
  }
}

}  // namespace goal_alignment_test

// The settings of plan_from_tracks (plan_from_tracks.hpp) in a light header: a robot stack's configuration can hold
// them without compiling the solvers (Eigen eigensolvers, Ceres, CGAL) in every translation unit.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/geometry/options.hpp>
#include <track2act/geometry/planar_motion.hpp>
#include <track2act/policy/open_loop_plan.hpp>

#include <string>

namespace t2a::policy {

// How plan_from_tracks models the object's motions.
//   kFull:   Algorithm 1's SE(3) motions (smoothed when asked), for objects lifted, tilted or flipped.
//   kPlanar: every motion refit as a planar one (geometry/planar_motion.hpp: a turn about the vertical through
//            the object's centre and a horizontal shift), for objects that stay on a horizontal support (pushes
//            and slides, drawers, doors): it removes what PnP constrains worst, the motion along the viewing ray.
//   kAuto:   planar unless the tracks show the object leaving its support (MotionModelTest).
enum class MotionModel { kFull, kPlanar, kAuto };

inline const char* to_string(MotionModel m) {
  switch (m) {
    case MotionModel::kFull: return "full";
    case MotionModel::kPlanar: return "planar";
    case MotionModel::kAuto: return "auto";
  }
  return "?";
}

// "full", "planar" or "auto"; InvalidArgument naming the value otherwise.
inline MotionModel motion_model_from_string(const std::string& name) {
  if (name == "full") return MotionModel::kFull;
  if (name == "planar") return MotionModel::kPlanar;
  if (name == "auto") return MotionModel::kAuto;
  throw InvalidArgument("unknown motion model '" + name + "' (full, planar or auto)");
}

// kAuto's test. The object leaves its support when, at some step, Algorithm 1's full motion
//   - lifts (or lowers) its centre by at least min_lift or tilts its vertical by at least min_tilt,
//   - explains the object's tracks clearly better there than the planar refit does: the refit's RMS reprojection
//     error at least min_gain_ratio times the full motion's plus min_gain_px,
//   - and at no step puts the object through its support: the lowest tenth of its points that stood above the
//     support plane, and of their feet on the plane where it rests there (within rest_height), at most max_sink
//     below it (where the plane was found; plan_from_tracks.hpp: support_probes).
// The track model's errors make PnP invent motions off the table that explain its tracks better than the refit
// (in 45 slides of the shipped tasks, seeds 200..204: up to 5.4 cm, most of them into the table, and 14 degrees),
// and noise that the full motion's extra freedom absorbs fits it better too; the sizes are a lift onto a shelf's
// and a pour's.
struct MotionModelTest {
  double min_lift = 0.05;                                   // m, along the base's vertical
  double min_tilt = 25.0 * 3.14159265358979323846 / 180.0;  // rad
  double min_gain_ratio = 1.5;
  double min_gain_px = 0.25;
  double max_sink = 0.01;     // m
  double rest_height = 0.10;  // m
};

// What kAuto weighed (TrackPlannerOptions::motion_test), at the step where the full motion leaves the support
// plane the most (or the first step that passed the test).
struct MotionModelEvidence {
  bool tested = false;          // kAuto ran the test
  bool leaves_support = false;  // the test's answer: the plan keeps the full motions
  int step = 0;
  double lift = 0.0;           // m, the full motion's vertical displacement of the object's centre
  double tilt = 0.0;           // rad, the angle it turns the vertical by
  double full_rms_px = 0.0;    // the object's tracks against the full motion
  double planar_rms_px = 0.0;  // against the planar refit
  double lowest = 0.0;         // m above the support plane: the lowest tenth of the moved probes (0: no plane)
};

// Where the grasp goes among the object's seen 3D points (their centre's height is the centroid's either way).
enum class GraspCentre {
  kCentroid,   // the paper's: the centroid of the points
  kFootprint,  // the middle of their extent on the base's horizontal plane (between the 5th and 95th percentiles
               // along base x and y): one view sees the top and the sides facing it, whose points pull the
               // centroid toward the camera, off the axis of a cylinder or a jug, where a pinch pushes it over
};

inline const char* to_string(GraspCentre g) { return g == GraspCentre::kCentroid ? "centroid" : "footprint"; }

// "centroid" or "footprint"; InvalidArgument naming the value otherwise.
inline GraspCentre grasp_centre_from_string(const std::string& name) {
  if (name == "centroid") return GraspCentre::kCentroid;
  if (name == "footprint") return GraspCentre::kFootprint;
  throw InvalidArgument("unknown grasp centre '" + name + "' (centroid or footprint)");
}

struct TrackPlannerOptions {
  geometry::RigidTransformOptions rigid;
  bool smooth = true;  // smooth the motions jointly (Ceres) before planning
  geometry::SmoothingOptions smoothing;
  geometry::OutlierRemovalOptions outliers;
  MotionModel motion = MotionModel::kFull;  // PipelineConfig::recommended() asks kAuto
  geometry::PlanarFitOptions planar;        // the planar refit (kPlanar, kAuto)
  MotionModelTest motion_test;              // kAuto's
  // With kPlanar and kAuto the grasp centre leaves out the object's points within support_margin (m) of the
  // support plane, fitted to the depth of the points that do not move (geometry/support_plane.hpp): table points
  // that a track model moved along with the object. 0: the centroid of the whole group, as with kFull; negative
  // or not finite: refused (plan_from_tracks throws InvalidArgument).
  double support_margin = 0.01;
  geometry::SupportPlaneOptions support;
  GraspCentre grasp_centre = GraspCentre::kCentroid;
  PlanOptions plan;
  DensifyOptions densify;
};

}  // namespace t2a::policy

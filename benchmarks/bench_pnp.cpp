// Robust PnP benchmark (issues 4 and 43): solve_pnp_ransac against the oracle and the peers, case by case.
//
// Problems: a 256x256 image, fx = fy = 256, cx = cy = 128 (the simulator's camera). Each problem places an object
// in the camera frame after its motion, then moves it back by a random rigid motion (rotation up to 30 degrees
// about a random axis through the object's centre, translation up to 0.15 m) to get the object points; the solvers
// recover that motion. Geometries:
//   cube   N points uniform in a 0.3 m cube 0.6..1.2 m in front of the camera;
//   plane  N points uniform on a 0.3 m square 0.6..1.2 m away whose normal is tilted 0..60 degrees from the
//          optical axis (all object points coplanar: P3P's and the DLT's weak case);
//   far    N points in a 0.5 m cube 3..4 m away (about 35 px wide: a near-affine projection).
// Gaussian pixel noise (sigma per axis, 1..3 px) on every inlier; a fraction of the pixels replaced by outliers
// uniform in the image. Seeded; 200 problems per case. Success: rotation error < 1 degree and translation error
// < 1 cm (far: < 5 degrees and < 10 cm). The inlier threshold is 4 px for every method (t2a's default).
//
// Methods:
//   t2a                solve_pnp_ransac with its defaults;
//   oracle             refine_pnp (least squares) from the true pose on the true inliers: the accuracy bound;
//   poselib_tuned      PoseLib's estimate_absolute_pose (LO-RANSAC + its final bundle adjustment) with RANSAC at
//                      p = 0.99 and no minimum iteration count: its fastest good configuration;
//   poselib_tuned_ls   the same with its final bundle adjustment as least squares on its inliers (a truncated loss
//                      at the threshold) instead of its default Cauchy loss at 1 px: on these problems PoseLib's
//                      most accurate and fastest configuration;
//   poselib_defaults   PoseLib's defaults (RANSAC p = 0.9999, at least 1000 iterations, 3x trials; Cauchy at 1 px);
//   opencv_*           solvePnPRansac + solvePnPRefineLM on its inliers: AP3P / SQPnP with OpenCV's defaults
//                      (100 iterations, 8 px, confidence 0.99) and AP3P with t2a's settings (up to 10000
//                      iterations, 4 px, confidence 0.9999).
// The peers are optional: PoseLib when configured with -DCMAKE_PREFIX_PATH pointing at tools/build-poselib.sh's
// prefix, OpenCV when its calib3d package is installed; the table says which were skipped.
// Each benchmark solves all problems of its case per iteration; the per-solve times give the median / p90.
#include <track2act/geometry/p3p.hpp>
#include <track2act/geometry/pnp.hpp>

#include <benchmark/benchmark.h>

#ifdef T2A_HAVE_OPENCV
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#endif
#ifdef T2A_HAVE_POSELIB
#include <PoseLib/robust.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace t2a::geometry;
constexpr double kPi = 3.14159265358979323846;
constexpr int kProblemsPerCase = 200;
constexpr double kThresholdPx = 4.0;  // t2a's default (PnpRansacOptions); every method uses it but opencv_ap3p/sqpnp

struct Problem {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<char> is_inlier;
  Se3d truth;
};

enum class Geometry { kCube, kPlane, kFar };

struct Case {
  Geometry geometry;
  int n;
  double outliers;
  double noise_px;

  std::string name() const {
    const char* g = geometry == Geometry::kCube ? "cube" : geometry == Geometry::kPlane ? "plane" : "far";
    return std::string(g) + "_N" + std::to_string(n) + "_out" +
           std::to_string(static_cast<int>(std::lround(outliers * 100))) + "_px" +
           std::to_string(static_cast<int>(std::lround(noise_px)));
  }
  double max_rotation_deg() const { return geometry == Geometry::kFar ? 5.0 : 1.0; }
  double max_translation_m() const { return geometry == Geometry::kFar ? 0.10 : 0.01; }
};

// clang-format off
const std::vector<Case> kCases = {
    // the common case, and outliers up to 80 %
    {Geometry::kCube, 400, 0.0, 1.0}, {Geometry::kCube, 400, 0.3, 1.0}, {Geometry::kCube, 400, 0.6, 1.0},
    {Geometry::kCube, 400, 0.8, 1.0}, {Geometry::kCube, 100, 0.8, 1.0}, {Geometry::kCube, 50, 0.3, 1.0},
    // few points
    {Geometry::kCube, 8, 0.0, 1.0}, {Geometry::kCube, 12, 0.0, 1.0}, {Geometry::kCube, 16, 0.0, 1.0},
    {Geometry::kCube, 12, 0.25, 1.0}, {Geometry::kCube, 16, 0.25, 1.0},
    // pixel noise
    {Geometry::kCube, 400, 0.3, 2.0}, {Geometry::kCube, 400, 0.3, 3.0},
    // planar targets
    {Geometry::kPlane, 400, 0.0, 1.0}, {Geometry::kPlane, 400, 0.3, 1.0}, {Geometry::kPlane, 100, 0.6, 1.0},
    {Geometry::kPlane, 12, 0.0, 1.0}, {Geometry::kPlane, 400, 0.3, 3.0},
    // distant objects
    {Geometry::kFar, 400, 0.0, 1.0}, {Geometry::kFar, 400, 0.3, 1.0}, {Geometry::kFar, 50, 0.3, 1.0},
};
// clang-format on

PinholeCamera bench_camera() { return PinholeCamera(256.0, 256.0, 128.0, 128.0); }

// A unit vector at `tilt` radians from +z, in a random direction.
Eigen::Vector3d tilted_normal(std::mt19937_64& rng, double tilt) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double phi = 2.0 * kPi * U(rng);
  return Eigen::Vector3d(std::sin(tilt) * std::cos(phi), std::sin(tilt) * std::sin(phi), std::cos(tilt));
}

// The object's points in the camera frame after the motion.
std::vector<Eigen::Vector3d> camera_points(std::mt19937_64& rng, const Case& c, Eigen::Vector3d* centre) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  if (c.geometry == Geometry::kPlane) {
    *centre = Eigen::Vector3d(0.0, 0.0, 0.6 + 0.6 * U(rng));
    const Eigen::Vector3d normal = tilted_normal(rng, U(rng) * 60.0 * kPi / 180.0);
    const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
    for (int i = 0; i < c.n; ++i) out.push_back(*centre + 0.3 * ((U(rng) - 0.5) * e1 + (U(rng) - 0.5) * e2));
    return out;
  }
  const bool far = c.geometry == Geometry::kFar;
  const double size = far ? 0.5 : 0.3;
  *centre = far ? Eigen::Vector3d(0.0, 0.0, 3.0 + U(rng)) : Eigen::Vector3d(0.0, 0.0, 0.6 + 0.6 * U(rng));
  for (int i = 0; i < c.n; ++i) {
    out.push_back(*centre + size * Eigen::Vector3d(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5));
  }
  return out;
}

Problem make_problem(std::mt19937_64& rng, const Case& c) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  const PinholeCamera cam = bench_camera();
  Eigen::Vector3d centre;
  const std::vector<Eigen::Vector3d> seen = camera_points(rng, c, &centre);
  const Eigen::Vector3d axis = Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized();
  const Eigen::Matrix3d R = so3_exp<double>(Eigen::Vector3d(axis * (U(rng) * 30.0 * kPi / 180.0)));
  const Eigen::Vector3d shift = Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized() * (U(rng) * 0.15);
  Problem p;
  // The motion rotates about the object's centre, then translates: truth * (its points before) = seen.
  const Eigen::Vector3d before = centre - shift;
  p.truth = Se3d(R, centre - R * before);
  const Se3d inverse = p.truth.inverse();
  for (const Eigen::Vector3d& Xc : seen) {
    p.points.push_back(inverse * Xc);
    p.pixels.push_back(cam.project<double>(Xc) + c.noise_px * Eigen::Vector2d(G(rng), G(rng)));
    p.is_inlier.push_back(1);
  }
  const int outliers = static_cast<int>(std::lround(c.outliers * c.n));
  for (int i = 0; i < outliers; ++i) {
    p.pixels[i] = Eigen::Vector2d(256.0 * U(rng), 256.0 * U(rng));
    p.is_inlier[i] = 0;
  }
  // Outliers are the first ones by construction; shuffle so no method can profit from the order.
  std::vector<int> order(c.n);
  for (int i = 0; i < c.n; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  Problem s;
  s.truth = p.truth;
  for (int i : order) {
    s.points.push_back(p.points[i]);
    s.pixels.push_back(p.pixels[i]);
    s.is_inlier.push_back(p.is_inlier[i]);
  }
  return s;
}

const std::vector<Problem>& problems(const Case& c) {
  static std::map<std::string, std::vector<Problem>> cache;
  const std::string name = c.name();
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  // Each case its own stream, whatever the list's order; BENCH_PNP_SEED=k draws another set of problems (a
  // held-out check of anything tuned on the default set).
  const char* extra = std::getenv("BENCH_PNP_SEED");
  const std::string key = name + (extra ? std::string("/") + extra : std::string());
  std::seed_seq seed(key.begin(), key.end());
  std::mt19937_64 rng(seed);
  std::vector<Problem> out;
  for (int k = 0; k < kProblemsPerCase; ++k) out.push_back(make_problem(rng, c));
  return cache.emplace(name, std::move(out)).first->second;
}

using Solver = std::function<Se3d(const Problem&)>;

Se3d solve_t2a(const Problem& p) {
  PnpRansacOptions options;  // the defaults
  options.max_reprojection_error = kThresholdPx;
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, bench_camera(), options);
  return r.pose;  // identity on failure: counts as a failure
}

Se3d solve_oracle(const Problem& p) {
  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2d> x;
  X.reserve(p.points.size());
  x.reserve(p.points.size());
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    if (p.is_inlier[i]) {
      X.push_back(p.points[i]);
      x.push_back(p.pixels[i]);
    }
  }
  Se3d pose = p.truth;
  refine_pnp(X, x, bench_camera(), &pose);
  return pose;
}

#ifdef T2A_HAVE_POSELIB
enum class PoseLibConfig { kDefaults, kTuned, kTunedLeastSquares };

Se3d solve_poselib(const Problem& p, PoseLibConfig config) {
  poselib::AbsolutePoseOptions opt;
  opt.max_error = kThresholdPx;
  if (config != PoseLibConfig::kDefaults) {
    opt.ransac.success_prob = 0.99;
    opt.ransac.min_iterations = 0;
  }
  if (config == PoseLibConfig::kTunedLeastSquares) {
    opt.bundle.loss_type = poselib::BundleOptions::LossType::TRUNCATED;
    opt.bundle.loss_scale = kThresholdPx;
  }
  poselib::Image image;
  image.camera = poselib::Camera("PINHOLE", {256.0, 256.0, 128.0, 128.0}, 256, 256);
  std::vector<char> inliers;
  const poselib::RansacStats stats = poselib::estimate_absolute_pose(p.pixels, p.points, opt, &image, &inliers);
  if (stats.num_inliers < 4) return Se3d();
  return Se3d(image.pose.R(), image.pose.t);
}
#endif

#ifdef T2A_HAVE_OPENCV
struct OpenCvRansac {
  int iterations = 100;
  float threshold_px = 8.0f;
  double confidence = 0.99;
};

Se3d solve_opencv(const Problem& p, int flags, const OpenCvRansac& cfg) {
  std::vector<cv::Point3d> X;
  std::vector<cv::Point2d> x;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    X.emplace_back(p.points[i].x(), p.points[i].y(), p.points[i].z());
    x.emplace_back(p.pixels[i].x(), p.pixels[i].y());
  }
  const cv::Matx33d K(256.0, 0.0, 128.0, 0.0, 256.0, 128.0, 0.0, 0.0, 1.0);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(X, x, K, cv::noArray(), rvec, tvec, false, cfg.iterations, cfg.threshold_px, cfg.confidence,
                            inliers, flags);
  } catch (const cv::Exception&) {
    ok = false;  // e.g. too few points for the method: a failure
  }
  if (!ok || inliers.size() < 4) return Se3d();
  std::vector<cv::Point3d> Xi;
  std::vector<cv::Point2d> xi;
  for (int i : inliers) {
    Xi.push_back(X[i]);
    xi.push_back(x[i]);
  }
  cv::solvePnPRefineLM(Xi, xi, K, cv::noArray(), rvec, tvec);
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = Rm.at<double>(r, c);
  }
  return Se3d(R, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
}
#endif

struct Row {
  double median_us = 0, p90_us = 0, rot_med_deg = 0, trans_med_mm = 0, success_pct = 0;
};
std::map<std::string, std::map<std::string, Row>> g_table;  // case -> method -> row

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())));
  return v[k];
}

void run_method(benchmark::State& state, const Case& c, const std::string& method, const Solver& solve) {
  const std::vector<Problem>& ps = problems(c);
  std::vector<double> times, rot, trans;
  int success = 0;
  bool first = true;
  for (auto _ : state) {
    for (const Problem& p : ps) {
      const auto t0 = std::chrono::steady_clock::now();
      const Se3d pose = solve(p);
      const auto t1 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(pose);
      times.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      if (first) {
        const double re = rotation_angle_between<double>(pose.rotation(), p.truth.rotation()) * 180.0 / kPi;
        const double te = (pose.translation() - p.truth.translation()).norm();
        rot.push_back(re);
        trans.push_back(te * 1000.0);
        success += (re < c.max_rotation_deg() && te < c.max_translation_m());
      }
    }
    first = false;
  }
  Row row;
  row.median_us = quantile(times, 0.5);
  row.p90_us = quantile(times, 0.9);
  row.rot_med_deg = quantile(rot, 0.5);
  row.trans_med_mm = quantile(trans, 0.5);
  row.success_pct = 100.0 * success / static_cast<double>(ps.size());
  state.counters["median_us"] = row.median_us;
  state.counters["p90_us"] = row.p90_us;
  state.counters["rot_med_deg"] = row.rot_med_deg;
  state.counters["trans_med_mm"] = row.trans_med_mm;
  state.counters["success_pct"] = row.success_pct;
  state.counters["problems"] = static_cast<double>(ps.size());
  g_table[c.name()][method] = row;
}

void BM_P3P(benchmark::State& state) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::vector<std::array<Eigen::Vector3d, 3>> xs, Xs;
  for (int k = 0; k < 1024; ++k) {
    const Se3d T(so3_exp<double>(Eigen::Vector3d(U(rng), U(rng), U(rng))),
                 Eigen::Vector3d(U(rng), U(rng), U(rng)) * 0.2);
    std::array<Eigen::Vector3d, 3> x, X;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d Xc(U(rng) * 0.3, U(rng) * 0.3, 0.9 + 0.3 * U(rng));
      X[i] = T.inverse() * Xc;
      x[i] = Xc.normalized();
    }
    xs.push_back(x);
    Xs.push_back(X);
  }
  std::vector<Se3d> poses;
  poses.reserve(4);
  std::size_t k = 0, solutions = 0;
  for (auto _ : state) {
    poses.clear();
    solutions += static_cast<std::size_t>(p3p(xs[k], Xs[k], &poses));
    benchmark::DoNotOptimize(poses.data());
    k = (k + 1) & 1023;
  }
  state.counters["solutions_per_call"] =
      benchmark::Counter(static_cast<double>(solutions) / static_cast<double>(state.iterations()));
}
BENCHMARK(BM_P3P);

const char* const kMethods[] = {
    "t2a",         "oracle",       "poselib_tuned",      "poselib_tuned_ls", "poselib_defaults",
    "opencv_ap3p", "opencv_sqpnp", "opencv_ap3p_matched"};

void register_all() {
  for (const Case& c : kCases) {
    auto add = [&](const std::string& method, int passes, Solver solver) {
      benchmark::RegisterBenchmark(("BM_PnP/" + c.name() + "/" + method).c_str(),
                                   [c, method, solver](benchmark::State& st) { run_method(st, c, method, solver); })
          ->Iterations(passes)
          ->Unit(benchmark::kMillisecond);
    };
    add("t2a", 5, solve_t2a);
    add("oracle", 5, solve_oracle);
#ifdef T2A_HAVE_POSELIB
    add("poselib_tuned", 3, [](const Problem& p) { return solve_poselib(p, PoseLibConfig::kTuned); });
    add("poselib_tuned_ls", 3, [](const Problem& p) { return solve_poselib(p, PoseLibConfig::kTunedLeastSquares); });
    add("poselib_defaults", 1, [](const Problem& p) { return solve_poselib(p, PoseLibConfig::kDefaults); });
#endif
#ifdef T2A_HAVE_OPENCV
    // OpenCV is slow: one pass of the problems.
    add("opencv_ap3p", 1, [](const Problem& p) { return solve_opencv(p, cv::SOLVEPNP_AP3P, OpenCvRansac()); });
    add("opencv_sqpnp", 1, [](const Problem& p) { return solve_opencv(p, cv::SOLVEPNP_SQPNP, OpenCvRansac()); });
    add("opencv_ap3p_matched", 1, [](const Problem& p) {
      return solve_opencv(p, cv::SOLVEPNP_AP3P, OpenCvRansac{10000, static_cast<float>(kThresholdPx), 0.9999});
    });
#endif
  }
}

void print_table() {
  std::printf("\nRobust PnP, %d problems per case, one thread (time: per solve, wall clock)\n", kProblemsPerCase);
  std::printf(
      "x_t2a: median time over t2a's; rot/orcl: median rotation error over the oracle's; "
      "succ-orcl: success points above the oracle's\n");
  std::printf("%-20s %-20s %10s %10s %9s %9s %7s | %8s %8s %9s\n", "case", "method", "median_us", "p90_us", "rot_deg",
              "trans_mm", "succ_%", "x_t2a", "rot/orcl", "succ-orcl");
  for (const Case& c : kCases) {
    const auto& rows = g_table[c.name()];
    if (!rows.count("t2a") || !rows.count("oracle")) continue;
    const Row& ours = rows.at("t2a");
    const Row& orc = rows.at("oracle");
    for (const char* m : kMethods) {
      if (!rows.count(m)) continue;
      const Row& r = rows.at(m);
      std::printf("%-20s %-20s %10.1f %10.1f %9.3f %9.2f %7.1f | %8.2f %8.3f %+9.1f\n", c.name().c_str(), m,
                  r.median_us, r.p90_us, r.rot_med_deg, r.trans_med_mm, r.success_pct, r.median_us / ours.median_us,
                  r.rot_med_deg / orc.rot_med_deg, r.success_pct - orc.success_pct);
    }
  }
#ifdef T2A_HAVE_POSELIB
  // Issue 43's targets, case by case: median rotation error at most PoseLib tuned's, success at least PoseLib
  // defaults', speed at least 10x PoseLib tuned's at 400 points and 3x at 12 points and at 80 % outliers.
  std::printf(
      "\nt2a against PoseLib (issue 43's targets: rot <= tuned's, success >= defaults', speed >= 10x tuned's at 400 "
      "points, 3x at 12 points and 80 %% outliers; beside them the same ratios against tuned_ls)\n");
  std::printf("%-20s %10s %10s %8s %7s %5s | %10s %9s\n", "case", "rot/tuned", "succ-dflt", "speedup", "target", "met",
              "rot/tun_ls", "speedup");
  int met = 0, cases = 0;
  for (const Case& c : kCases) {
    const auto& rows = g_table[c.name()];
    if (!rows.count("t2a") || !rows.count("poselib_tuned") || !rows.count("poselib_defaults") ||
        !rows.count("poselib_tuned_ls")) {
      continue;
    }
    const Row& ours = rows.at("t2a");
    const Row& tuned = rows.at("poselib_tuned");
    const Row& ls = rows.at("poselib_tuned_ls");
    const Row& dflt = rows.at("poselib_defaults");
    const double speedup = tuned.median_us / ours.median_us;
    const double speed_target = c.n >= 400 && c.outliers < 0.8 ? 10.0 : (c.n == 12 || c.outliers >= 0.8) ? 3.0 : 0.0;
    const bool ok =
        ours.rot_med_deg <= tuned.rot_med_deg && ours.success_pct >= dflt.success_pct && speedup >= speed_target;
    met += ok;
    ++cases;
    std::printf("%-20s %10.3f %+10.1f %8.2f %7.1f %5s | %10.3f %9.2f\n", c.name().c_str(),
                ours.rot_med_deg / tuned.rot_med_deg, ours.success_pct - dflt.success_pct, speedup, speed_target,
                ok ? "yes" : "no", ours.rot_med_deg / ls.rot_med_deg, ls.median_us / ours.median_us);
  }
  std::printf("targets met on %d of %d cases\n", met, cases);
#else
  std::printf("(PoseLib not found at configure time: its rows are skipped; build it with tools/build-poselib.sh)\n");
#endif
#ifndef T2A_HAVE_OPENCV
  std::printf("(OpenCV not found at configure time: its rows are skipped)\n");
#endif
}

}  // namespace

int main(int argc, char** argv) {
#ifdef T2A_HAVE_OPENCV
  cv::setNumThreads(1);
#endif
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_table();
  return 0;
}

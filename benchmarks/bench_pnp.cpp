// Robust PnP benchmark (issue 4). Problems: 256x256 image, fx = fy = 256, cx = cy = 128; N object points uniform in
// a 0.3 m cube whose centre is 0.6 to 1.2 m in front of the camera (object frame = camera frame before the motion);
// a random object motion about the cube's centre (rotation up to 30 deg about a random axis, translation up to
// 0.15 m); 1 px Gaussian pixel noise; a fraction of the pixels replaced by outliers uniform in the image; seeded,
// 200 problems per case. Success: rotation error < 1 deg and translation error < 1 cm.
// Methods: t2a (solve_pnp_ransac, defaults), oracle (refine_pnp from the true pose on the true inliers), and with
// OpenCV solvePnPRansac + solvePnPRefineLM on its inliers: opencv_ap3p / opencv_sqpnp with OpenCV's defaults
// (100 iterations, 8 px, confidence 0.99: the configuration the issue measured), and opencv_ap3p_matched with
// t2a's settings (up to 10000 iterations, 4 px, confidence 0.9999).
// Each benchmark solves all 200 problems per iteration; per-solve times give the median / p90 counters.
#include <track2act/geometry/p3p.hpp>
#include <track2act/geometry/pnp.hpp>

#include <benchmark/benchmark.h>

#ifdef T2A_HAVE_OPENCV
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace t2a::geometry;
constexpr double kPi = 3.14159265358979323846;
constexpr int kProblemsPerCase = 200;

struct Problem {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<char> is_inlier;
  Se3d truth;
};

struct Case {
  int n;
  double outliers;
  std::string name() const {
    return "N" + std::to_string(n) + "_out" + std::to_string(static_cast<int>(std::lround(outliers * 100)));
  }
};

const std::vector<Case> kCases = {{400, 0.0}, {400, 0.3}, {400, 0.6}, {50, 0.3}};

PinholeCamera bench_camera() { return PinholeCamera(256.0, 256.0, 128.0, 128.0); }

Problem make_problem(std::mt19937_64& rng, int n, double outlier_ratio) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  const PinholeCamera cam = bench_camera();
  Problem p;
  const Eigen::Vector3d centre(0.0, 0.0, 0.6 + 0.6 * U(rng));
  const Eigen::Vector3d axis = Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized();
  const Eigen::Matrix3d R = so3_exp<double>(Eigen::Vector3d(axis * (U(rng) * 30.0 * kPi / 180.0)));
  const Eigen::Vector3d shift = Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized() * (U(rng) * 0.15);
  p.truth = Se3d(R, shift + centre - R * centre);  // rotate about the cube's centre, then translate
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d X = centre + 0.3 * Eigen::Vector3d(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5);
    p.points.push_back(X);
    p.pixels.push_back(cam.project<double>(p.truth * X) + Eigen::Vector2d(G(rng), G(rng)));
    p.is_inlier.push_back(1);
  }
  const int outliers = static_cast<int>(std::lround(outlier_ratio * n));
  for (int i = 0; i < outliers; ++i) {
    p.pixels[i] = Eigen::Vector2d(256.0 * U(rng), 256.0 * U(rng));
    p.is_inlier[i] = 0;
  }
  // Outliers are the first ones by construction; shuffle so no method can profit from the order.
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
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
  auto it = cache.find(c.name());
  if (it != cache.end()) return it->second;
  std::mt19937_64 rng(20240 + static_cast<std::uint64_t>(c.n) * 1000 + static_cast<std::uint64_t>(c.outliers * 100));
  std::vector<Problem> out;
  for (int k = 0; k < kProblemsPerCase; ++k) out.push_back(make_problem(rng, c.n, c.outliers));
  return cache.emplace(c.name(), std::move(out)).first->second;
}

using Solver = std::function<Se3d(const Problem&)>;

Se3d solve_t2a(const Problem& p) {
  const PnpResult r = solve_pnp_ransac(p.points, p.pixels, bench_camera());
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

#ifdef T2A_HAVE_OPENCV
constexpr double kThresholdPx = 4.0;  // t2a default (PnpRansacOptions); the matched OpenCV row uses it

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
  const bool ok = cv::solvePnPRansac(X, x, K, cv::noArray(), rvec, tvec, false, cfg.iterations, cfg.threshold_px,
                                     cfg.confidence, inliers, flags);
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
        success += (re < 1.0 && te < 0.01);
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

void register_all() {
  for (const Case& c : kCases) {
    auto add = [&](const std::string& method, Solver solver) {
      benchmark::RegisterBenchmark(("BM_PnP/" + c.name() + "/" + method).c_str(),
                                   [c, method, solver](benchmark::State& st) { run_method(st, c, method, solver); })
          ->Iterations(method.rfind("opencv", 0) == 0 ? 1 : 5)  // OpenCV is slow: one pass of 200 solves
          ->Unit(benchmark::kMillisecond);
    };
    add("t2a", solve_t2a);
    add("oracle", solve_oracle);
#ifdef T2A_HAVE_OPENCV
    add("opencv_ap3p", [](const Problem& p) { return solve_opencv(p, cv::SOLVEPNP_AP3P, OpenCvRansac()); });
    add("opencv_sqpnp", [](const Problem& p) { return solve_opencv(p, cv::SOLVEPNP_SQPNP, OpenCvRansac()); });
    add("opencv_ap3p_matched", [](const Problem& p) {
      return solve_opencv(p, cv::SOLVEPNP_AP3P, OpenCvRansac{10000, static_cast<float>(kThresholdPx), 0.9999});
    });
#endif
  }
}

void print_table() {
  std::printf("\nRobust PnP, %d problems per case, one thread (time: per solve, wall clock)\n", kProblemsPerCase);
  std::printf(
      "time/t2a: median time over t2a's; rot/oracle: median rotation error over the oracle's; "
      "succ-orcl: success points above the oracle\n");
  std::printf("%-12s %-20s %10s %10s %9s %9s %8s | %10s %10s %10s\n", "case", "method", "median_us", "p90_us",
              "rot_deg", "trans_mm", "succ_%", "time/t2a", "rot/oracle", "succ-orcl");
  for (const Case& c : kCases) {
    const auto& rows = g_table[c.name()];
    if (!rows.count("t2a") || !rows.count("oracle")) continue;
    const Row& ours = rows.at("t2a");
    const Row& orc = rows.at("oracle");
    for (const char* m : {"t2a", "oracle", "opencv_ap3p", "opencv_sqpnp", "opencv_ap3p_matched"}) {
      if (!rows.count(m)) continue;
      const Row& r = rows.at(m);
      std::printf("%-12s %-20s %10.1f %10.1f %9.3f %9.2f %8.1f | %10.2f %10.3f %+10.1f\n", c.name().c_str(), m,
                  r.median_us, r.p90_us, r.rot_med_deg, r.trans_med_mm, r.success_pct, r.median_us / ours.median_us,
                  r.rot_med_deg / orc.rot_med_deg, r.success_pct - orc.success_pct);
    }
  }
#ifndef T2A_HAVE_OPENCV
  std::printf("(OpenCV not found at configure time: no OpenCV rows)\n");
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

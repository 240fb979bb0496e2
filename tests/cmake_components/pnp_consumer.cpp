// Built against track2act::geometry alone (Eigen only): recovers a known pose from synthetic correspondences.
#include <track2act/geometry.hpp>

#include <cstdio>
#include <vector>

int main() {
  const t2a::geometry::PinholeCamera camera(500.0, 500.0, 320.0, 240.0);
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.1, -0.05, 2.0, 0.2, -0.1, 0.3;  // (v, w)
  const t2a::geometry::Se3d truth = t2a::geometry::Se3d::exp(xi);
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d X(0.05 * (i % 7) - 0.15, 0.04 * (i % 5) - 0.1, 0.03 * (i % 3));
    const Eigen::Vector3d c = truth.rotation() * X + truth.translation();
    points.push_back(X);
    pixels.emplace_back(camera.fx * c.x() / c.z() + camera.cx, camera.fy * c.y() / c.z() + camera.cy);
  }
  const t2a::geometry::PnpResult result = t2a::geometry::solve_pnp_ransac(points, pixels, camera);
  const double error = (result.pose.translation() - truth.translation()).norm();
  std::printf("geometry component: PnP %s, %zu inliers, translation error %.2e m\n", result.ok() ? "ok" : "failed",
              result.num_inliers, error);
  return result.ok() && error < 1e-6 ? 0 : 1;
}

// PinholeCamera: intrinsics fx, fy, cx, cy (no skew, no distortion); projection of camera-frame points to
// pixels and back-projection of pixels to normalised coordinates and unit bearings.
// Convention: pixel x ~ K X_cam with K = [fx 0 cx; 0 fy cy; 0 0 1]; X_cam = R X + t for object points X.
#pragma once

#include <track2act/core/error.hpp>

#include <Eigen/Core>

#include <cmath>
#include <string>

namespace t2a::geometry {

struct PinholeCamera {
  double fx = 1.0;
  double fy = 1.0;
  double cx = 0.0;
  double cy = 0.0;

  PinholeCamera() = default;
  PinholeCamera(double fx_, double fy_, double cx_, double cy_) : fx(fx_), fy(fy_), cx(cx_), cy(cy_) {}

  // From a 3x3 intrinsic matrix; throws InvalidArgument if K has skew, a bad last row or non-positive focals.
  static PinholeCamera from_matrix(const Eigen::Matrix3d& K) {
    const double tol = 1e-9 * (std::abs(K(0, 0)) + std::abs(K(1, 1)) + 1.0);
    if (!K.allFinite() || std::abs(K(0, 1)) > tol || std::abs(K(1, 0)) > tol || std::abs(K(2, 0)) > tol ||
        std::abs(K(2, 1)) > tol || std::abs(K(2, 2) - 1.0) > 1e-9) {
      throw InvalidArgument(
          "PinholeCamera::from_matrix: K must be [fx 0 cx; 0 fy cy; 0 0 1] (finite, no skew, K(2,2) = 1)");
    }
    PinholeCamera cam(K(0, 0), K(1, 1), K(0, 2), K(1, 2));
    if (!cam.is_valid()) {
      throw InvalidArgument("PinholeCamera::from_matrix: focal lengths must be positive, got fx = " +
                            std::to_string(K(0, 0)) + ", fy = " + std::to_string(K(1, 1)));
    }
    return cam;
  }

  Eigen::Matrix3d matrix() const {
    Eigen::Matrix3d K;
    K << fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0;
    return K;
  }

  // Finite intrinsics with positive focal lengths.
  bool is_valid() const {
    return std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy) && fx > 0.0 && fy > 0.0;
  }

  // Pixel of a camera-frame point (caller checks X.z() > 0). Templated so ceres::Jet works.
  template <typename Scalar>
  Eigen::Matrix<Scalar, 2, 1> project(const Eigen::Matrix<Scalar, 3, 1>& X) const {
    const Scalar iz = Scalar(1) / X.z();
    return Eigen::Matrix<Scalar, 2, 1>(Scalar(fx) * X.x() * iz + Scalar(cx), Scalar(fy) * X.y() * iz + Scalar(cy));
  }

  // Point on the z = 1 plane that projects to the pixel.
  Eigen::Vector2d normalize(const Eigen::Vector2d& pixel) const {
    return Eigen::Vector2d((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  }

  // Pixel of a point on the z = 1 plane.
  Eigen::Vector2d denormalize(const Eigen::Vector2d& xn) const {
    return Eigen::Vector2d(fx * xn.x() + cx, fy * xn.y() + cy);
  }

  // Unit-length viewing ray of a pixel, in the camera frame (z > 0).
  Eigen::Vector3d bearing(const Eigen::Vector2d& pixel) const {
    const Eigen::Vector2d xn = normalize(pixel);
    return Eigen::Vector3d(xn.x(), xn.y(), 1.0).normalized();
  }
};

}  // namespace t2a::geometry

// Small value types shared by every stage: image sizes and the row-major float matrices that
// hold tensors in PyTorch order (rows = first dimension).
#pragma once

#include <Eigen/Core>

namespace t2a {

// Width and height of an image in pixels; pixel coordinates (u, v) = (x, y) = (column, row).
struct ImageSize {
  int width = 0;
  int height = 0;

  friend bool operator==(ImageSize a, ImageSize b) { return a.width == b.width && a.height == b.height; }
  friend bool operator!=(ImageSize a, ImageSize b) { return !(a == b); }
};

// A (rows, cols) float matrix in row-major order: a 2-D tensor with PyTorch's memory layout.
using MatrixRowF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// N points with (x, y) pixel coordinates, one per row.
using Points2f = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;

}  // namespace t2a

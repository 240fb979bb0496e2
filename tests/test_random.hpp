// Random vectors for test data, drawn in statements of their own. The order in which a call's arguments are
// evaluated is unspecified (g++ goes last to first, clang first to last), so Eigen::Vector3d(d(rng), d(rng), d(rng))
// gives each compiler other data. These draw the last coordinate first, as g++ did, so the data that the tests'
// tolerances were set on stay as they were and every compiler sees them.
#pragma once

#include <Eigen/Core>

namespace t2a_test {

template <class Dist, class Rng>
Eigen::Vector2d draw2(Dist& d, Rng& rng) {
  const double y = d(rng), x = d(rng);
  return {x, y};
}

template <class Dist, class Rng>
Eigen::Vector3d draw3(Dist& d, Rng& rng) {
  const double z = d(rng), y = d(rng), x = d(rng);
  return {x, y, z};
}

}  // namespace t2a_test

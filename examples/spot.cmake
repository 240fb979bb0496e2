# The Spot adapter (examples/spot/): built only with -DTRACK2ACT_BUILD_SPOT=ON and the Spot C++ SDK installed.
include(${CMAKE_CURRENT_LIST_DIR}/spot/spot.cmake)

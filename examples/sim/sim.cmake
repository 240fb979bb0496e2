# The simulated robot (MuJoCo + headless EGL rendering): an INTERFACE target for examples and tests.
# MuJoCo is a dependency of the examples only, never of the library headers.
include_guard(GLOBAL)
find_package(mujoco 2.2 REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS EGL OpenGL)
add_library(track2act_sim INTERFACE)
target_include_directories(track2act_sim INTERFACE "${CMAKE_CURRENT_LIST_DIR}")
target_link_libraries(track2act_sim INTERFACE track2act::track2act mujoco::mujoco OpenGL::EGL OpenGL::OpenGL)

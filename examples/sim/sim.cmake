# The simulated robot (MuJoCo + headless EGL rendering) and the pipeline episodes on it: a static library for the
# examples and tests. Its two sources are the only ones that compile the planner (Eigen eigensolvers, Ceres,
# CGAL: about a minute each); every program and test that runs episodes links them instead.
# MuJoCo is a dependency of the examples only, never of the library headers.
include_guard(GLOBAL)
find_package(mujoco 2.2 REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS EGL OpenGL)
# Debian's MuJoCo 2.2 package lists /usr/include/libqhull_r/ among its include folders without depending on the
# package that provides it; CMake refuses a library linked to a target with a missing include folder.
get_target_property(t2a_mujoco_includes mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
set(t2a_mujoco_existing "")
foreach(dir ${t2a_mujoco_includes})
  if(EXISTS "${dir}")
    list(APPEND t2a_mujoco_existing "${dir}")
  endif()
endforeach()
set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${t2a_mujoco_existing}")
add_library(track2act_sim STATIC ${CMAKE_CURRENT_LIST_DIR}/t2a_sim/episode.cpp ${CMAKE_CURRENT_LIST_DIR}/t2a_sim/dataset.cpp)
target_include_directories(track2act_sim PUBLIC "${CMAKE_CURRENT_LIST_DIR}" "${CMAKE_CURRENT_LIST_DIR}/../common")
target_link_libraries(track2act_sim PUBLIC track2act::track2act mujoco::mujoco OpenGL::EGL OpenGL::OpenGL
                                    PRIVATE track2act_dev_flags)

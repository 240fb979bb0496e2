# A project that vendors track2act as a subfolder: add_subdirectory + track2act::track2act.
cmake_minimum_required(VERSION 3.25)
project(track2act_subdirectory_consumer LANGUAGES CXX)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../.. track2act)
add_executable(consumer ../cmake_consumer_main.cpp)
target_link_libraries(consumer PRIVATE track2act::track2act)

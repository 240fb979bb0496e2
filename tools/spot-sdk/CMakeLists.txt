# Builds the parts of the Boston Dynamics Spot C++ SDK that t2a-spot and the Spot emulator need, from an unmodified
# checkout given as SPOT_SDK_DIR, with Debian 12's Protobuf, gRPC, Eigen and CLI11 (tools/build-spot-sdk.sh drives
# it). Nothing of the SDK is copied here: sources and protos are read from the checkout, outputs go to the build and
# install folders.
#
# Why not the SDK's own cpp/CMakeLists.txt: it needs a Protobuf CMake config (Debian ships none, and CMake 3.25's
# FindProtobuf protobuf_generate names outputs relative to the calling folder, not to IMPORT_DIRS), it copies the
# protos into the checkout, and it compiles every client source twice (shared and static) plus its examples.
# This project compiles each source once and installs the same package the SDK does: CMake package `bosdyn` with
# the targets bosdyn::bosdyn_api and bosdyn::bosdyn_client (shared), headers under include/.
cmake_minimum_required(VERSION 3.16)
project(bosdyn_for_track2act LANGUAGES CXX)

set(SPOT_SDK_DIR "" CACHE PATH "An unmodified checkout of boston-dynamics/spot-cpp-sdk (the folder with cpp/ and protos/)")
if(NOT EXISTS "${SPOT_SDK_DIR}/cpp/CMakeLists.txt" OR NOT EXISTS "${SPOT_SDK_DIR}/protos/bosdyn/api")
  message(FATAL_ERROR "SPOT_SDK_DIR='${SPOT_SDK_DIR}' is not a spot-cpp-sdk checkout (no cpp/CMakeLists.txt or "
                      "protos/bosdyn/api there)")
endif()
file(STRINGS "${SPOT_SDK_DIR}/cpp/CMakeLists.txt" sdk_project_line REGEX "^project *\\(bosdyn VERSION")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" SDK_VERSION "${sdk_project_line}")
if(NOT SDK_VERSION)
  message(FATAL_ERROR "cannot read the SDK version from ${SPOT_SDK_DIR}/cpp/CMakeLists.txt")
endif()
message(STATUS "Spot C++ SDK ${SDK_VERSION} from ${SPOT_SDK_DIR}")

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)

find_package(Protobuf REQUIRED)  # Debian: FindProtobuf (module); no config
find_package(gRPC CONFIG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
get_target_property(grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)

# ---- bosdyn_api: every proto of protos/, generated relative to the import folder (upstream protobuf_generate's
# semantics), so that "bosdyn/api/x.proto" becomes <gen>/bosdyn/api/x.pb.{h,cc} as the SDK's includes expect.
set(proto_root "${SPOT_SDK_DIR}/protos")
set(gen_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
file(GLOB_RECURSE proto_files RELATIVE "${proto_root}" CONFIGURE_DEPENDS "${proto_root}/*.proto")
set(api_sources)
foreach(rel IN LISTS proto_files)
  string(REGEX REPLACE "\\.proto$" "" stem "${rel}")
  set(outs "${gen_dir}/${stem}.pb.cc" "${gen_dir}/${stem}.pb.h" "${gen_dir}/${stem}.grpc.pb.cc"
           "${gen_dir}/${stem}.grpc.pb.h")
  add_custom_command(
    OUTPUT ${outs}
    COMMAND ${CMAKE_COMMAND} -E make_directory "${gen_dir}"
    COMMAND protobuf::protoc -I "${proto_root}" --cpp_out "${gen_dir}" --grpc_out "${gen_dir}"
            "--plugin=protoc-gen-grpc=${grpc_cpp_plugin}" "${rel}"
    DEPENDS "${proto_root}/${rel}" protobuf::protoc
    WORKING_DIRECTORY "${proto_root}"
    COMMENT "protoc ${rel}"
    VERBATIM)
  list(APPEND api_sources "${gen_dir}/${stem}.pb.cc" "${gen_dir}/${stem}.grpc.pb.cc")
endforeach()

add_library(bosdyn_api SHARED ${api_sources})
target_include_directories(bosdyn_api PUBLIC $<BUILD_INTERFACE:${gen_dir}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bosdyn_api PUBLIC protobuf::libprotobuf gRPC::grpc++ Threads::Threads)
# Generated code: its warnings are not ours to fix.
target_compile_options(bosdyn_api PRIVATE -w)

# ---- bosdyn_client: every source of cpp/bosdyn, once.
file(GLOB_RECURSE client_sources CONFIGURE_DEPENDS "${SPOT_SDK_DIR}/cpp/bosdyn/*.cpp")
add_library(bosdyn_client SHARED ${client_sources})
target_include_directories(bosdyn_client PUBLIC $<BUILD_INTERFACE:${SPOT_SDK_DIR}/cpp>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bosdyn_client PUBLIC bosdyn_api Eigen3::Eigen)
target_compile_options(bosdyn_client PRIVATE -w)
set_target_properties(bosdyn_api bosdyn_client PROPERTIES VERSION ${SDK_VERSION} SOVERSION ${SDK_VERSION})

# ---- Install: libraries, the SDK's headers and the generated ones, and a `bosdyn` package.
install(TARGETS bosdyn_api bosdyn_client EXPORT bosdynTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY "${SPOT_SDK_DIR}/cpp/bosdyn" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.h" PATTERN "*.hpp")
install(DIRECTORY "${gen_dir}/" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(DIRECTORY "${proto_root}/" DESTINATION ${CMAKE_INSTALL_DATADIR}/bosdyn/protos FILES_MATCHING PATTERN "*.proto")
install(FILES "${SPOT_SDK_DIR}/LICENSE" DESTINATION ${CMAKE_INSTALL_DATADIR}/bosdyn)
set(config_dir ${CMAKE_INSTALL_LIBDIR}/cmake/bosdyn)
install(EXPORT bosdynTargets NAMESPACE bosdyn:: FILE bosdynTargets.cmake DESTINATION ${config_dir})
include(CMakePackageConfigHelpers)
configure_package_config_file(bosdynConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfig.cmake"
                              INSTALL_DESTINATION ${config_dir})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/bosdynConfigVersion.cmake" VERSION ${SDK_VERSION}
                                 COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/bosdynConfigVersion.cmake"
        DESTINATION ${config_dir})

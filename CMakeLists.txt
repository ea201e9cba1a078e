cmake_minimum_required(VERSION 3.18...3.31)
project(totalcapture VERSION 0.1.0
        DESCRIPTION "Markerless body capture: C++ core"
        LANGUAGES CXX)

# ----------------------------------------------------------------- options
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TC_NATIVE "Optimise for the build machine's CPU (-march=native)" OFF)
# ON: build the module, fail when pybind11 is missing. AUTO: build it when
# pybind11 is found for the Python interpreter, skip it (with a warning)
# otherwise. OFF: never. Wheel builds (scikit-build-core) always use ON.
if(SKBUILD)
  set(TC_BUILD_PYTHON ON CACHE STRING "Build the pybind11 extension module totalcapture._core (ON, AUTO, OFF)" FORCE)
else()
  set(TC_BUILD_PYTHON AUTO CACHE STRING "Build the pybind11 extension module totalcapture._core (ON, AUTO, OFF)")
endif()
set_property(CACHE TC_BUILD_PYTHON PROPERTY STRINGS ON AUTO OFF)
if(SKBUILD)
  set(_tc_default_extras OFF)
else()
  set(_tc_default_extras ON)
endif()
option(BUILD_TESTING "Build the C++ tests (run with ctest)" ${_tc_default_extras})
option(TC_BUILD_BENCH "Build the bench_core micro-benchmark" ${_tc_default_extras})
option(TC_BUILD_TOOLS "Build the model_info tool" ${_tc_default_extras})

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
endif()

include(${CMAKE_CURRENT_SOURCE_DIR}/third_party.cmake)

# Warnings and CPU flags for the project's own targets.
add_library(tc_compile_options INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(tc_compile_options INTERFACE -Wall -Wextra -Wpedantic)
  if(TC_NATIVE)
    target_compile_options(tc_compile_options INTERFACE -march=native)
  endif()
endif()

# ------------------------------------------------------------ core library
# One folder per layer; every .cpp in these layers belongs to the core.
file(GLOB TC_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/model/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/io/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/costs/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/pointcloud/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/render/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/solver/*.cpp)
add_library(tc_core STATIC ${TC_CORE_SOURCES})
target_include_directories(tc_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
set_target_properties(tc_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Ceres: the per-frame solver; FLANN: the point cloud kd-tree (cpp/pointcloud).
target_link_libraries(tc_core
  PUBLIC Eigen3::Eigen Ceres::ceres PkgConfig::FLANN Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json tc_compile_options)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  # FLANN's pkg-config file names HDF5 and MPI libraries; record only the
  # shared libraries that are actually used.
  target_link_options(tc_core INTERFACE "LINKER:--as-needed")
endif()

# -------------------------------------------------------- python extension
if(TC_PYTHON_MODULE)
  pybind11_add_module(_core MODULE
    cpp/bindings/module.cpp
    cpp/bindings/numpy_input.cpp
    cpp/bindings/lbs_model_bindings.cpp
    cpp/bindings/model_file_bindings.cpp
    cpp/bindings/frank_model_bindings.cpp
    cpp/bindings/adam_model_bindings.cpp
    cpp/bindings/option_class.cpp
    cpp/bindings/options_bindings.cpp
    cpp/bindings/track_bindings.cpp
    cpp/bindings/camera_input.cpp
    cpp/bindings/render_bindings.cpp)
  target_link_libraries(_core PRIVATE tc_core tc_compile_options)
  install(TARGETS _core LIBRARY DESTINATION totalcapture)
  # The schemas are the one source of truth for file formats; ship them in the package.
  install(DIRECTORY data_schema/ DESTINATION totalcapture/data_schema FILES_MATCHING PATTERN "*.json")
endif()

# -------------------------------------------------------------------- tools
if(TC_BUILD_TOOLS)
  add_executable(model_info cpp/tools/model_info.cpp)
  target_link_libraries(model_info PRIVATE tc_core nlohmann_json::nlohmann_json tc_compile_options)
  add_executable(fit_frame cpp/tools/fit_frame.cpp)
  target_link_libraries(fit_frame PRIVATE tc_core nlohmann_json::nlohmann_json tc_compile_options)
endif()

if(TC_BUILD_BENCH)
  add_executable(bench_core bench/bench_core.cpp tests/cpp/random_model.cpp)
  target_include_directories(bench_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp)
  target_link_libraries(bench_core PRIVATE tc_core tc_compile_options)
  add_executable(bench_solver bench/bench_solver.cpp tests/cpp/random_model.cpp)
  target_include_directories(bench_solver PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp)
  target_link_libraries(bench_solver PRIVATE tc_core tc_compile_options)
endif()

# -------------------------------------------------------------------- tests
if(BUILD_TESTING)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

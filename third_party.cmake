# Third-party dependencies of totalcapture, all from Debian packages (plus
# pybind11 from pip or Debian). Each missing one stops the configure with the
# package to install. Defines the imported targets:
#   Eigen3::Eigen, Ceres::ceres, PkgConfig::FLANN, nlohmann_json::nlohmann_json,
#   Threads::Threads, and (when TC_BUILD_PYTHON) pybind11::module.
include_guard(GLOBAL)

find_package(Threads REQUIRED)

# Eigen 3 (header only).
find_package(Eigen3 3.3 CONFIG QUIET)
if(NOT TARGET Eigen3::Eigen)
  message(FATAL_ERROR "Eigen 3 not found: install it with `apt-get install libeigen3-dev`")
endif()
message(STATUS "Eigen ${Eigen3_VERSION}")

# Ceres Solver (Debian's 2.1 config pulls in glog, gflags and SuiteSparse).
find_package(Ceres CONFIG QUIET)
if(NOT Ceres_FOUND OR NOT TARGET Ceres::ceres)
  message(FATAL_ERROR "Ceres Solver not found: install it with `apt-get install libceres-dev`")
endif()
message(STATUS "Ceres ${Ceres_VERSION}")

# FLANN, through its pkg-config module.
find_package(PkgConfig QUIET)
if(NOT PKG_CONFIG_FOUND)
  message(FATAL_ERROR "pkg-config not found (needed to find FLANN): install it with `apt-get install pkg-config`")
endif()
pkg_check_modules(FLANN QUIET IMPORTED_TARGET flann)
if(NOT FLANN_FOUND)
  message(FATAL_ERROR "FLANN not found: install it with `apt-get install libflann-dev`")
endif()
message(STATUS "FLANN ${FLANN_VERSION}")

# nlohmann/json (header only), for the model file manifest.
find_package(nlohmann_json 3.2 CONFIG QUIET)
if(NOT TARGET nlohmann_json::nlohmann_json)
  message(FATAL_ERROR "nlohmann/json not found: install it with `apt-get install nlohmann-json3-dev`")
endif()
message(STATUS "nlohmann_json ${nlohmann_json_VERSION}")

# Python and pybind11, for the _core extension module. Sets TC_PYTHON_MODULE
# when the module is to be built (see TC_BUILD_PYTHON in CMakeLists.txt).
set(TC_PYTHON_MODULE OFF)
if(TC_BUILD_PYTHON STREQUAL "AUTO")
  set(_tc_python_required OFF)
elseif(TC_BUILD_PYTHON)
  set(_tc_python_required ON)
endif()
if(DEFINED _tc_python_required)
  set(_tc_python_problem "")
  set(Python_FIND_VIRTUALENV FIRST)
  find_package(Python 3.8 COMPONENTS Interpreter Development.Module QUIET)
  if(NOT Python_FOUND)
    set(_tc_python_problem "Python 3 with its development headers not found: install them with `apt-get install python3-dev`")
  else()
    if(NOT pybind11_DIR)
      # A pip-installed pybind11 tells where its CMake package is.
      execute_process(
        COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
        OUTPUT_VARIABLE _tc_pybind11_dir
        OUTPUT_STRIP_TRAILING_WHITESPACE
        ERROR_QUIET
        RESULT_VARIABLE _tc_pybind11_result)
      if(_tc_pybind11_result EQUAL 0 AND EXISTS "${_tc_pybind11_dir}")
        set(pybind11_DIR "${_tc_pybind11_dir}" CACHE PATH "pybind11 CMake package directory")
      endif()
    endif()
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 2.10 CONFIG QUIET)
    if(NOT pybind11_FOUND)
      set(_tc_python_problem "pybind11 not found for ${Python_EXECUTABLE}: install it with `pip install pybind11` or `apt-get install pybind11-dev`")
    endif()
  endif()
  if(_tc_python_problem STREQUAL "")
    set(TC_PYTHON_MODULE ON)
    message(STATUS "pybind11 ${pybind11_VERSION} for Python ${Python_VERSION} (${Python_EXECUTABLE})")
  elseif(_tc_python_required)
    message(FATAL_ERROR "${_tc_python_problem} (or configure with -DTC_BUILD_PYTHON=OFF)")
  else()
    message(WARNING "${_tc_python_problem}; the Python module _core is not built (TC_BUILD_PYTHON=AUTO)")
  endif()
endif()

cmake_minimum_required(VERSION 3.25)
project(GimbalCal VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Calibrate IMUs on a 2-axis motorised gimbal, and drive the gimbal")

# A compiler cache speeds up rebuilds where one is installed; the build never needs it.
find_program(GIMBALCAL_CCACHE ccache)
if(GIMBALCAL_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  # Paths inside the source tree are hashed relative to the build folder, so a clone
  # anywhere else (a fresh CI checkout) reuses the objects of another.
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1
                                  "${GIMBALCAL_CCACHE}")
endif()

# Vendored with add_subdirectory(): build only the libraries by default.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(_gimbalcal_top ON)
else()
  set(_gimbalcal_top OFF)
endif()

option(GIMBALCAL_BUILD_TESTS      "Build the test suites"          ${_gimbalcal_top})
option(GIMBALCAL_BUILD_TOOLS      "Build gimbal-ctl, imucal-fit, gimbal-sim" ${_gimbalcal_top})
option(GIMBALCAL_BUILD_EXAMPLES   "Build the examples"             ${_gimbalcal_top})
option(GIMBALCAL_BUILD_BENCHMARKS "Build the benchmarks"           ${_gimbalcal_top})
option(GIMBALCAL_INSTALL          "Generate install rules"         ${_gimbalcal_top})
option(GIMBALCAL_WITH_SOCKETCAN   "Build the SocketCAN transport"  ON)
option(GIMBALCAL_WITH_LIBUSB      "Build the libusb gateway enumeration" ON)
option(GIMBALCAL_WERROR           "Treat warnings as errors"       OFF)
# OFF; ON or address: AddressSanitizer + UBSan; thread: ThreadSanitizer (the threaded parts' tests).
set(GIMBALCAL_SANITIZE OFF CACHE STRING "Sanitizers: OFF, ON (= address: ASan+UBSan) or thread (TSan)")
set_property(CACHE GIMBALCAL_SANITIZE PROPERTY STRINGS OFF ON address thread)
option(GIMBALCAL_BUILD_FUZZERS    "Build libFuzzer targets (clang; instruments every target)" OFF)
# The Python package `gimbalcal` (pybind11): on by default when pybind11 is found, except
# in sanitizer and fuzzer builds (a plain python3 cannot load an instrumented extension).
set(GIMBALCAL_BUILD_PYTHON AUTO CACHE STRING "Build the Python package gimbalcal: AUTO (when pybind11 is found), ON or OFF")
set_property(CACHE GIMBALCAL_BUILD_PYTHON PROPERTY STRINGS AUTO ON OFF)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GimbalCalWarnings)
include(GNUInstallDirs)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
if(_gimbalcal_top)
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
  set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
endif()
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED CONFIG)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(libimucal)
add_subdirectory(libgimbal)
if(GIMBALCAL_BUILD_TOOLS)
  find_package(CLI11 REQUIRED)
  add_subdirectory(tools)
endif()
include(GimbalCalPython)
if(GIMBALCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GIMBALCAL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(GIMBALCAL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(GIMBALCAL_INSTALL)
  include(GimbalCalInstall)
endif()
if(GIMBALCAL_PYTHON)
  add_subdirectory(python)
endif()

# One test executable per library (plus the end-to-end system suite), each test discovered by CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

# Data shared beside the clone (e.g. ../shared/data/imu_tk-xsens): tests that need it
# skip with a message when it is absent.
set(GIMBALCAL_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder of shared reference recordings (too large for the repository)")

add_library(gimbalcal_testsupport INTERFACE)
target_include_directories(gimbalcal_testsupport INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(gimbalcal_testsupport INTERFACE
  GIMBALCAL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  GIMBALCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GIMBALCAL_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  GIMBALCAL_SHARED_DATA_DIR="${GIMBALCAL_SHARED_DATA_DIR}")

function(gimbalcal_test_suite name dir label)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cpp)
  if(NOT _srcs)
    return()
  endif()
  add_executable(${name} ${_srcs})
  target_link_libraries(${name} PRIVATE ${ARGN} gimbalcal_testsupport GTest::gtest GTest::gmock GTest::gtest_main)
  gimbalcal_target_defaults(${name})
  if(name STREQUAL "gimbal_tests")
    gtest_discover_tests(${name} TEST_FILTER "-${GIMBALCAL_THREADED_SUITES}"
                         PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
    # One label (gtest_discover_tests flattens a list): ctest -L matches by regex, so
    # both `-L unit` and `-L threads` select these.
    gtest_discover_tests(${name} TEST_FILTER "${GIMBALCAL_THREADED_SUITES}"
                         PROPERTIES LABELS "${label}_threads" DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

gimbalcal_test_suite(imucal_tests imucal unit GimbalCal::imucal)
# The suites that run more than one thread (the virtual gimbal's background thread, the
# session's reader, the recorder's writer, PTYs and blocking links) also carry the label
# `unit_threads`: the ThreadSanitizer build (GIMBALCAL_SANITIZE=thread) runs exactly these.
set(GIMBALCAL_THREADED_SUITES
    "VirtualGimbal*:Session*:Controller*:Recorder*:SerialPort*:Pty*:MemoryPipe*:MemoryCanBus*:ByteStreamContract*:FrameBusContract*:SteadyClock*:FakeClock*")
gimbalcal_test_suite(gimbal_tests gimbal unit GimbalCal::gimbal Threads::Threads)
gimbalcal_test_suite(system_tests system system GimbalCal::gimbal)
# Statistical system tests that take more than ~10 s under ASan (CI's sanitizer job skips label `slow`).
gimbalcal_test_suite(slow_tests slow slow GimbalCal::imucal GimbalCal::gimbal fmt::fmt Threads::Threads)

add_subdirectory(fuzz)

# The tools' behaviour as a user meets it (exit codes, messages, files): shell scripts.
if(GIMBALCAL_BUILD_TOOLS)
  file(GLOB _cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
  foreach(_t ${_cli_tests})
    get_filename_component(_n ${_t} NAME_WE)
    add_test(NAME cli.${_n} COMMAND bash ${_t} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
    set_tests_properties(cli.${_n} PROPERTIES LABELS system TIMEOUT 300)
    if(_n STREQUAL "gimbal_ctl" OR _n STREQUAL "gimbal_sim" OR _n STREQUAL "gimbal_upload" OR _n STREQUAL "gimbal_identify")
      # gimbal-ctl's streaming loop over the in-process gimbal and gimbal-sim's server thread.
      set_tests_properties(cli.${_n} PROPERTIES LABELS "system;threads")
    endif()
    if(_n STREQUAL "gimbal_liveview")
      # A minute of real time over PTYs (three runs at once, two attached readers).
      set_tests_properties(cli.${_n} PROPERTIES LABELS "system;slow")
    endif()
    if(_n STREQUAL "end_to_end")
      # A minute of real time over a PTY: not repeated under the sanitizers.
      set_tests_properties(cli.${_n} PROPERTIES LABELS "system;slow")
    endif()
    if(_n MATCHES "^(end_to_end|gimbal_liveview|gimbal_safety|gimbal_faults)$")
      # Real-time runs over PTYs with SCHED_FIFO loops and their own simulators: two of
      # them at once on a 2-core machine starve each other's gimbal-sim (a lost link).
      set_tests_properties(cli.${_n} PROPERTIES RESOURCE_LOCK realtime_pty)
    endif()
  endforeach()
endif()

# A consumer project built against the *installed* packages (CMake config and pkg-config).
if(GIMBALCAL_INSTALL AND NOT GIMBALCAL_SANITIZE)
  add_test(NAME install.consumer
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/consumer_test.sh
            ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}/examples/consumer)
  set_tests_properties(install.consumer PROPERTIES LABELS system TIMEOUT 600)
endif()

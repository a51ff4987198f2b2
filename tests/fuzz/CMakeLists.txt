# Fuzz targets. Each <name>_fuzz.cpp is built twice:
#  - always, with replay_main.cpp, as the ctest `fuzz.replay.<name>` that runs
#    the seed corpus and every crash regression (also under the sanitizers);
#  - with GIMBALCAL_BUILD_FUZZERS=ON and clang, as a libFuzzer binary
#    build/bin/fuzz-<name> (scripts/fuzz.sh runs them for a bounded time).
file(GLOB _fuzz_targets CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)

# The libFuzzer binaries compile only the library sources their parser needs,
# instrumented, instead of both libraries: the fuzz stage of CI then builds in
# about a minute rather than a full instrumented build of the fit and the simulator.
set(_im ${PROJECT_SOURCE_DIR}/libimucal/src)
set(_gb ${PROJECT_SOURCE_DIR}/libgimbal/src)
set(_fuzz_common ${_im}/error.cpp)
set(_fuzz_run_log ${_im}/run_log.cpp ${_im}/io/run_log_reader.cpp ${_im}/io/run_log_text.cpp
    ${_im}/io/run_log_writer.cpp ${_im}/io/file_io.cpp ${_im}/sensors.cpp
    ${_im}/io/column_map.cpp ${_im}/io/matlab_log_reader.cpp)
set(_fuzz_sources_run_log ${_fuzz_run_log})
set(_fuzz_sources_calibration_json ${_im}/calibration_io.cpp ${_im}/json_error.cpp ${_im}/sensor_terms.cpp
    ${_im}/sensors.cpp ${_im}/sensor_model.cpp ${_im}/io/file_io.cpp)
set(_fuzz_sources_frame_decoder ${_gb}/codec/frame_codec.cpp ${_gb}/codec/protocol.cpp)
set(_fuzz_sources_profile ${_gb}/profile/profile.cpp ${_gb}/control/servo_command.cpp
    ${_gb}/codec/protocol.cpp ${_im}/io/file_io.cpp)

foreach(_src ${_fuzz_targets})
  get_filename_component(_name ${_src} NAME_WE)
  string(REPLACE "_fuzz" "" _name ${_name})
  set(_dirs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${_name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${_name})
  add_executable(fuzz-replay-${_name} ${_src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
  target_link_libraries(fuzz-replay-${_name} PRIVATE GimbalCal::gimbal GimbalCal::imucal)
  gimbalcal_target_defaults(fuzz-replay-${_name})
  add_test(NAME fuzz.replay.${_name} COMMAND fuzz-replay-${_name} ${_dirs})
  set_tests_properties(fuzz.replay.${_name} PROPERTIES LABELS unit)
  if(GIMBALCAL_BUILD_FUZZERS)
    if(NOT DEFINED _fuzz_sources_${_name})
      message(FATAL_ERROR "tests/fuzz: list the library sources fuzz target '${_name}' needs")
    endif()
    add_executable(fuzz-${_name} ${_src} ${_fuzz_common} ${_fuzz_sources_${_name}})
    target_include_directories(fuzz-${_name} PRIVATE
      ${PROJECT_SOURCE_DIR}/libimucal/include ${PROJECT_BINARY_DIR}/libimucal/include ${_im}
      ${PROJECT_SOURCE_DIR}/libgimbal/include ${PROJECT_BINARY_DIR}/libgimbal/include ${_gb})
    target_compile_features(fuzz-${_name} PRIVATE cxx_std_23)
    target_link_libraries(fuzz-${_name} PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt)
    gimbalcal_target_defaults(fuzz-${_name})
    target_link_options(fuzz-${_name} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()

# Fuzz targets. Each <name>_fuzz.cpp is built twice:
#  - always, with replay_main.cpp, as the ctest `fuzz.replay.<name>` that runs
#    the seed corpus and every crash regression (also under ASan/UBSan);
#  - with GIMBALCAL_BUILD_FUZZERS=ON and clang, as a libFuzzer binary
#    build/bin/fuzz-<name> (scripts/fuzz.sh runs them for a bounded time).
file(GLOB _fuzz_targets CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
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
    add_executable(fuzz-${_name} ${_src})
    target_link_libraries(fuzz-${_name} PRIVATE GimbalCal::gimbal GimbalCal::imucal)
    target_compile_options(fuzz-${_name} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz-${_name} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()

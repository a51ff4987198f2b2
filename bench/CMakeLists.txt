# Google Benchmark programs: bench/<name>_bench.cpp → build/bin/bench-<name>.
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(_src ${_benches})
  get_filename_component(_name ${_src} NAME_WE)
  string(REPLACE "_bench" "" _name ${_name})
  add_executable(bench-${_name} ${_src})
  target_link_libraries(bench-${_name} PRIVATE GimbalCal::imucal GimbalCal::gimbal benchmark::benchmark)
  gimbalcal_target_defaults(bench-${_name})
endforeach()

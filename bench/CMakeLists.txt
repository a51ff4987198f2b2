# Google Benchmark programs: bench/<name>_bench.cpp → build/bin/bench-<name>.
# Shared reference recordings beside the clone (same cache variable as the tests').
set(GIMBALCAL_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder of shared reference recordings (too large for the repository)")
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(_src ${_benches})
  get_filename_component(_name ${_src} NAME_WE)
  string(REPLACE "_bench" "" _name ${_name})
  add_executable(bench-${_name} ${_src})
  target_link_libraries(bench-${_name} PRIVATE GimbalCal::imucal GimbalCal::gimbal benchmark::benchmark)
  target_compile_definitions(bench-${_name} PRIVATE GIMBALCAL_SHARED_DATA_DIR="${GIMBALCAL_SHARED_DATA_DIR}")
  gimbalcal_target_defaults(bench-${_name})
endforeach()
# The soak shares its run with the slow test (tests/gimbal/soak.hpp).
if(TARGET bench-soak)
  target_include_directories(bench-soak PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endif()

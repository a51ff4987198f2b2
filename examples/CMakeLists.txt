# Example programs, built in CI. examples/consumer/ is a separate project that
# tests/install/consumer_test.sh builds against the installed packages.
file(GLOB _examples CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(_src ${_examples})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(example-${_name} ${_src})
  target_link_libraries(example-${_name} PRIVATE GimbalCal::imucal GimbalCal::gimbal fmt::fmt)
  gimbalcal_target_defaults(example-${_name})
endforeach()

# Install rules: libraries, headers, CMake package (GimbalCal::imucal, GimbalCal::gimbal), pkg-config.
include(CMakePackageConfigHelpers)
set(GIMBALCAL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/GimbalCal)

install(TARGETS imucal gimbal EXPORT GimbalCalTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/libimucal/include/imucal
                  ${PROJECT_BINARY_DIR}/libimucal/include/imucal
                  ${PROJECT_SOURCE_DIR}/libgimbal/include/gimbal
                  ${PROJECT_BINARY_DIR}/libgimbal/include/gimbal
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT GimbalCalTargets NAMESPACE GimbalCal:: DESTINATION ${GIMBALCAL_CMAKE_DIR})

get_target_property(_imucal_type imucal TYPE)
if(_imucal_type STREQUAL "STATIC_LIBRARY")
  set(GIMBALCAL_STATIC ON)
else()
  set(GIMBALCAL_STATIC OFF)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/GimbalCalConfig.cmake.in
  ${PROJECT_BINARY_DIR}/GimbalCalConfig.cmake INSTALL_DESTINATION ${GIMBALCAL_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/GimbalCalConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/GimbalCalConfig.cmake ${PROJECT_BINARY_DIR}/GimbalCalConfigVersion.cmake
  DESTINATION ${GIMBALCAL_CMAKE_DIR})

# The .pc files find the prefix from where they lie (${pcfiledir}), so an installed tree
# keeps working when moved or installed with `cmake --install --prefix` elsewhere: one
# `..` per component of LIBDIR/pkgconfig (lib/x86_64-linux-gnu/pkgconfig needs three).
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(GIMBALCAL_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
else()
  file(RELATIVE_PATH _pc_up "/_/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/_")
  string(REGEX REPLACE "/$" "" _pc_up "${_pc_up}")
  set(GIMBALCAL_PC_PREFIX "\${pcfiledir}/${_pc_up}")
endif()
foreach(_dir LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${_dir}}")
    set(GIMBALCAL_PC_${_dir} "${CMAKE_INSTALL_${_dir}}")
  else()
    set(GIMBALCAL_PC_${_dir} "\${prefix}/${CMAKE_INSTALL_${_dir}}")
  endif()
endforeach()
foreach(_pc imucal gimbal)
  configure_file(${PROJECT_SOURCE_DIR}/cmake/gimbalcal-${_pc}.pc.in
    ${PROJECT_BINARY_DIR}/gimbalcal-${_pc}.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/gimbalcal-${_pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endforeach()

# The example motion profiles, so that an installed gimbal-ctl has a profile to run.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/profiles/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/gimbalcal/profiles FILES_MATCHING PATTERN "*.txt")

# libgimbal: hardware, protocol, control, recording, the virtual gimbal. Sits on libimucal.
file(GLOB_RECURSE _gimbal_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# Optional transports live in their own folders so they can be left out cleanly.
list(FILTER _gimbal_sources EXCLUDE REGEX "/src/transport/socketcan/")
list(FILTER _gimbal_sources EXCLUDE REGEX "/src/transport/libusb/")
add_library(gimbal ${_gimbal_sources})
add_library(GimbalCal::gimbal ALIAS gimbal)
set_target_properties(gimbal PROPERTIES
  EXPORT_NAME gimbal OUTPUT_NAME gimbalcal-gimbal
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_compile_features(gimbal PUBLIC cxx_std_23)
include(GenerateExportHeader)
generate_export_header(gimbal BASE_NAME GIMBAL
  EXPORT_FILE_NAME ${CMAKE_CURRENT_BINARY_DIR}/include/gimbal/export.hpp)
target_include_directories(gimbal PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(gimbal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(gimbal PUBLIC GimbalCal::imucal PRIVATE fmt::fmt nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(gimbal PRIVATE GIMBALCAL_VERSION_STRING="${PROJECT_VERSION}")

if(GIMBALCAL_WITH_SOCKETCAN)
  file(GLOB _can_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/transport/socketcan/*.cpp)
  if(_can_sources)
    target_sources(gimbal PRIVATE ${_can_sources})
  endif()
  target_compile_definitions(gimbal PRIVATE GIMBALCAL_WITH_SOCKETCAN=1)
endif()
if(GIMBALCAL_WITH_LIBUSB)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
  file(GLOB _usb_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/transport/libusb/*.cpp)
  if(_usb_sources)
    target_sources(gimbal PRIVATE ${_usb_sources})
  endif()
  target_link_libraries(gimbal PRIVATE PkgConfig::LIBUSB)
  target_compile_definitions(gimbal PRIVATE GIMBALCAL_WITH_LIBUSB=1)
endif()
gimbalcal_target_defaults(gimbal)

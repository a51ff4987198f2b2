# libimucal: the mathematics and the file formats. Never depends on libgimbal.
file(GLOB_RECURSE _imucal_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(imucal ${_imucal_sources})
add_library(GimbalCal::imucal ALIAS imucal)
set_target_properties(imucal PROPERTIES
  EXPORT_NAME imucal OUTPUT_NAME gimbalcal-imucal
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_compile_features(imucal PUBLIC cxx_std_23)
include(GenerateExportHeader)
generate_export_header(imucal BASE_NAME IMUCAL
  EXPORT_FILE_NAME ${CMAKE_CURRENT_BINARY_DIR}/include/imucal/export.hpp)
target_include_directories(imucal PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(imucal
  PUBLIC Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json fmt::fmt)
if(TARGET NLopt::nlopt)
  target_link_libraries(imucal PRIVATE NLopt::nlopt)
else()
  target_link_libraries(imucal PRIVATE NLopt::nlopt_cxx)
endif()
gimbalcal_target_defaults(imucal)

# The fit's passes run small fixed-size Eigen products per sample; at -O2 GCC leaves
# many of them as out-of-line calls. -O3 (optimised builds only) inlines them.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/fit/fit.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
endif()

# The Python package `gimbalcal`: the extension gimbalcal._core (pybind11, the static
# libraries linked in) and the pure-Python part, assembled in the build tree as
# ${GIMBALCAL_PYTHON_DIR}/gimbalcal so that PYTHONPATH=${GIMBALCAL_PYTHON_DIR} imports it.
set(GIMBALCAL_PYTHON_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "Folder holding the built gimbalcal package")

file(GLOB _py_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(gimbalcal_core MODULE ${_py_sources})
set_target_properties(gimbalcal_core PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${GIMBALCAL_PYTHON_DIR}/gimbalcal)
target_link_libraries(gimbalcal_core PRIVATE GimbalCal::imucal)
gimbalcal_target_defaults(gimbalcal_core)

# The pure-Python files, copied beside the extension (a build step, so an edit is picked up).
file(GLOB _py_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gimbalcal/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/gimbalcal/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/gimbalcal/py.typed)
set(_py_copies)
foreach(_f ${_py_files})
  get_filename_component(_n ${_f} NAME)
  add_custom_command(OUTPUT ${GIMBALCAL_PYTHON_DIR}/gimbalcal/${_n}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${_f} ${GIMBALCAL_PYTHON_DIR}/gimbalcal/${_n}
    DEPENDS ${_f} VERBATIM)
  list(APPEND _py_copies ${GIMBALCAL_PYTHON_DIR}/gimbalcal/${_n})
endforeach()
add_custom_target(gimbalcal_python ALL DEPENDS ${_py_copies})
add_dependencies(gimbalcal_core gimbalcal_python)

# Install: into the interpreter's own package folder below the prefix (Debian:
# PREFIX/lib/python3.N/dist-packages, on sys.path for /usr/local), else PYTHONPATH.
execute_process(COMMAND ${Python_EXECUTABLE} -c
  "import sysconfig; print('dist-packages' if 'dist-packages' in sysconfig.get_path('platlib') else 'site-packages')"
  OUTPUT_VARIABLE _py_site OUTPUT_STRIP_TRAILING_WHITESPACE)
set(GIMBALCAL_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/${_py_site}"
    CACHE STRING "Where cmake --install puts the gimbalcal package, relative to the prefix")
if(GIMBALCAL_INSTALL)
  install(TARGETS gimbalcal_core LIBRARY DESTINATION ${GIMBALCAL_PYTHON_INSTALL_DIR}/gimbalcal)
  install(FILES ${_py_files} DESTINATION ${GIMBALCAL_PYTHON_INSTALL_DIR}/gimbalcal)
endif()

if(GIMBALCAL_BUILD_TESTS)
  # The C++ side of the bit-for-bit test of Corrector.apply: imucal::ImuCorrector on raw
  # samples read from a binary file.
  add_executable(python-corrector-reference ${PROJECT_SOURCE_DIR}/tests/python/corrector_reference.cpp)
  target_link_libraries(python-corrector-reference PRIVATE GimbalCal::imucal)
  gimbalcal_target_defaults(python-corrector-reference)
  if(GIMBALCAL_BUILD_TOOLS)
    set(_bin ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
  else()
    set(_bin "")
  endif()
  add_test(NAME python.pytest
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python.pytest PROPERTIES LABELS unit TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${GIMBALCAL_PYTHON_DIR};GIMBALCAL_PYTHON_BUILD_DIR=${CMAKE_CURRENT_BINARY_DIR};GIMBALCAL_BIN_DIR=${_bin};GIMBALCAL_CORRECTOR_REFERENCE=$<TARGET_FILE:python-corrector-reference>;GIMBALCAL_TEST_DATA_DIR=${PROJECT_SOURCE_DIR}/tests/data")
endif()

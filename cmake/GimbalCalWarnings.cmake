# Warnings and sanitizers for this project's own targets only (never global flags).
function(gimbalcal_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
  if(GIMBALCAL_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  string(TOLOWER "${GIMBALCAL_SANITIZE}" _sanitize)
  if(_sanitize STREQUAL "thread")
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  elseif(GIMBALCAL_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    # GCC 12 reports false maybe-uninitialized warnings inside Eigen's products
    # when instrumented; the uninstrumented -Werror build keeps the check.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
    endif()
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  if(GIMBALCAL_BUILD_FUZZERS)
    # Undefined behaviour aborts, so libFuzzer reports it as a crash like a memory error.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                           -fno-sanitize-recover=all)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  # clang 16-18 implement what libstdc++ 12's <expected> needs (P0848) but do not
  # advertise it; without this std::expected is missing under clang.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 16
     AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 19)
    target_compile_options(${target} PUBLIC -Wno-builtin-macro-redefined -U__cpp_concepts -D__cpp_concepts=202002L)
  endif()
endfunction()

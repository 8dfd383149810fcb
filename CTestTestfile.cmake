# `ctest` in the repository root runs the native build's tests (the C unit tests under ASan and
# UBSan, and the native executable's --help), so that `cmake --build build-native && ctest` does
# what it says. CMake never writes this file: the build trees are build-*/, this one is committed.
# ctest reads it with the repository root as its working directory (relative paths below).
if(NOT EXISTS "build-native/firmware/tests/CTestTestfile.cmake")
  message(FATAL_ERROR "ctest: no native build with its C tests in build-native/ "
    "(run `bash scripts/setup.sh`, or `cmake --preset native`, then `cmake --build build-native`)")
endif()
subdirs("build-native")

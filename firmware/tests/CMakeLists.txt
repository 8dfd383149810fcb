# C unit tests of the core (cmocka), built with AddressSanitizer and UBSan and run by ctest.
find_library(CMOCKA_LIBRARY NAMES cmocka REQUIRED)
find_path(CMOCKA_INCLUDE_DIR NAMES cmocka.h REQUIRED)

foreach(name core store protocol edges io pair sets axes tick actuator)
    add_executable(test_${name} test_${name}.c)
    target_link_libraries(test_${name} PRIVATE crane_fw_asan ${CMOCKA_LIBRARY})
    target_include_directories(test_${name} PRIVATE ${CMOCKA_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_options(test_${name} PRIVATE -Wall -Wextra -Werror)
    add_test(NAME fw_${name} COMMAND test_${name})
    set_tests_properties(fw_${name} PROPERTIES ENVIRONMENT
        "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1"
        TIMEOUT 120)
endforeach()

# The native executable: --help works and names its options.
add_test(NAME fw_native_help COMMAND crane_fw_native --help)
set_tests_properties(fw_native_help PROPERTIES PASS_REGULAR_EXPRESSION "--api-mode")

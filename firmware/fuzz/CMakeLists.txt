# libFuzzer harnesses of the core (docs/testing.md "Fuzzing the firmware"): `cmake --preset fuzz`
# (clang, CRANE_FUZZ=ON) builds build-fuzz/firmware/fuzz/fuzz_{serial,radio,table}; scripts/fuzz.sh
# runs them. The core and the native RAM flash port are compiled again here with coverage
# instrumentation for libFuzzer and AddressSanitizer + UBSan, every UBSan finding fatal.
if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CRANE_FUZZ needs clang (libFuzzer): use `cmake --preset fuzz`")
endif()

set(CRANE_FUZZ_SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
add_library(crane_fw_fuzz STATIC ${CRANE_CORE_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/../ports/native/fw_native.c)
add_dependencies(crane_fw_fuzz wire_gen)
target_include_directories(crane_fw_fuzz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../ports/native
    ${CMAKE_CURRENT_SOURCE_DIR}/../core/include ${WIRE_GEN_DIR})
target_compile_definitions(crane_fw_fuzz PUBLIC CRANE_MAX_TAPS=${CRANE_MAX_TAPS} CRANE_RING_TICKS=${CRANE_RING_TICKS})
target_compile_options(crane_fw_fuzz PRIVATE ${CRANE_WARNINGS} -O1 -fsanitize=fuzzer-no-link ${CRANE_FUZZ_SAN})

foreach(name serial radio table)
    add_executable(fuzz_${name} fuzz_${name}.c)
    target_link_libraries(fuzz_${name} PRIVATE crane_fw_fuzz)
    target_compile_options(fuzz_${name} PRIVATE ${CRANE_WARNINGS} -O1 -fsanitize=fuzzer ${CRANE_FUZZ_SAN})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer ${CRANE_FUZZ_SAN})
endforeach()

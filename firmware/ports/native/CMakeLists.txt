# Native port: the core as libcrane_fw.so (ctypes, no sanitizers), libcrane_fw.a, the pty
# executable crane_fw_native, and a sanitized static variant for the C unit tests.

set_target_properties(crane_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(crane_core PRIVATE -O2)

set(NATIVE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/fw_native.c)

add_library(crane_fw SHARED $<TARGET_OBJECTS:crane_core> ${NATIVE_SOURCES})
add_library(crane_fw_static STATIC $<TARGET_OBJECTS:crane_core> ${NATIVE_SOURCES})
set_target_properties(crane_fw_static PROPERTIES OUTPUT_NAME crane_fw)
foreach(t crane_fw crane_fw_static)
    add_dependencies(${t} wire_gen)
    target_include_directories(${t} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
        ${CMAKE_CURRENT_SOURCE_DIR}/../../core/include ${WIRE_GEN_DIR})
    target_compile_definitions(${t} PUBLIC CRANE_MAX_TAPS=${CRANE_MAX_TAPS} CRANE_RING_TICKS=${CRANE_RING_TICKS} CRANE_AXES=${CRANE_AXES})
    target_compile_options(${t} PRIVATE ${CRANE_WARNINGS} -O2)
endforeach()

add_executable(crane_fw_native ${CMAKE_CURRENT_SOURCE_DIR}/main.c)
target_link_libraries(crane_fw_native PRIVATE crane_fw_static)
target_compile_options(crane_fw_native PRIVATE ${CRANE_WARNINGS})

# Sanitized variant of the same sources, for the unit tests only.
set(CRANE_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
add_library(crane_fw_asan STATIC ${CRANE_CORE_SOURCES} ${NATIVE_SOURCES})
add_dependencies(crane_fw_asan wire_gen)
target_include_directories(crane_fw_asan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
    ${CMAKE_CURRENT_SOURCE_DIR}/../../core/include ${CMAKE_CURRENT_SOURCE_DIR}/../../core/src ${WIRE_GEN_DIR})
target_compile_definitions(crane_fw_asan PUBLIC CRANE_MAX_TAPS=${CRANE_MAX_TAPS} CRANE_RING_TICKS=${CRANE_RING_TICKS} CRANE_AXES=${CRANE_AXES})
target_compile_options(crane_fw_asan PRIVATE ${CRANE_WARNINGS})
target_compile_options(crane_fw_asan PUBLIC ${CRANE_SANITIZE})
target_link_options(crane_fw_asan PUBLIC ${CRANE_SANITIZE})

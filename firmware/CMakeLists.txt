# Firmware: the portable core, the generated wire header, and one port per build tree.

set(WIRE_SPEC ${CRANE_WIRE_SPEC})
set(WIRE_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(WIRE_GEN_H ${WIRE_GEN_DIR}/wire_gen.h)
add_custom_command(
    OUTPUT ${WIRE_GEN_H}
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/gen_wire.py ${WIRE_SPEC} ${WIRE_GEN_H}
    DEPENDS ${WIRE_SPEC} ${CMAKE_CURRENT_SOURCE_DIR}/tools/gen_wire.py
    COMMENT "Generating wire_gen.h from spec/wire.json")
add_custom_target(wire_gen DEPENDS ${WIRE_GEN_H})

set(CRANE_WARNINGS -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion)

file(GLOB CRANE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/src/*.c)

# Core as an object library so the same sources go into every port (and into the
# native static and shared libraries) compiled with that port's flags.
add_library(crane_core OBJECT ${CRANE_CORE_SOURCES})
add_dependencies(crane_core wire_gen)
target_include_directories(crane_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include ${WIRE_GEN_DIR})
target_compile_definitions(crane_core PUBLIC CRANE_MAX_TAPS=${CRANE_MAX_TAPS} CRANE_RING_TICKS=${CRANE_RING_TICKS} CRANE_AXES=${CRANE_AXES})
target_compile_options(crane_core PRIVATE ${CRANE_WARNINGS})
# The tick (fw_device.c) is the one hot path: on the boards it is optimised for speed even in a
# size-optimised (MinSizeRel) image, so the per-axis loop and the tap loop keep their values in
# registers (docs/firmware.md "Axes": the several-axes tick bound).
if(NOT CRANE_PORT STREQUAL "native")
    set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/core/src/fw_device.c TARGET_DIRECTORY crane_core
                                PROPERTIES COMPILE_OPTIONS "-O2")
endif()

add_subdirectory(ports/${CRANE_PORT})

# The C unit tests (cmocka) of the native build; an installed Python package builds the native
# library and executable without them (crane_shaper.build passes -DCRANE_NATIVE_TESTS=OFF).
option(CRANE_NATIVE_TESTS "Build the cmocka unit tests in the native build" ON)
if(CRANE_PORT STREQUAL "native" AND CRANE_NATIVE_TESTS)
    add_subdirectory(tests)
endif()

# libFuzzer harnesses (clang only; the `fuzz` preset): firmware/fuzz, docs/testing.md.
option(CRANE_FUZZ "Build the libFuzzer harnesses of the core (needs clang)" OFF)
if(CRANE_FUZZ)
    add_subdirectory(fuzz)
endif()

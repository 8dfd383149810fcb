cmake_minimum_required(VERSION 3.20)
project(crane_shaper_firmware VERSION 0.1.0 LANGUAGES C)

# One port per build tree: native (tests, simulation, ctypes library), lpc1768, mps2-an385.
set(CRANE_PORT "native" CACHE STRING "Firmware port: native, lpc1768 or mps2-an385")
set_property(CACHE CRANE_PORT PROPERTY STRINGS native lpc1768 mps2-an385)
# Build defaults come from the one spec (wire.json "build"); -DCRANE_MAX_TAPS=... overrides them.
set(CRANE_WIRE_SPEC ${CMAKE_CURRENT_SOURCE_DIR}/firmware/spec/wire.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CRANE_WIRE_SPEC})
file(READ ${CRANE_WIRE_SPEC} CRANE_WIRE_JSON)
string(JSON CRANE_SPEC_MAX_TAPS GET "${CRANE_WIRE_JSON}" build max_taps)
string(JSON CRANE_SPEC_RING_TICKS GET "${CRANE_WIRE_JSON}" build ring_ticks)
# A board may name its own build sizes (wire.json boards[].ring_ticks): the port's board entry wins
# over the build default (board name = CRANE_PORT upper-cased, '-' as '_').
string(TOUPPER "${CRANE_PORT}" CRANE_BOARD_NAME)
string(REPLACE "-" "_" CRANE_BOARD_NAME "${CRANE_BOARD_NAME}")
string(JSON CRANE_SPEC_BOARDS LENGTH "${CRANE_WIRE_JSON}" boards)
math(EXPR CRANE_SPEC_LAST_BOARD "${CRANE_SPEC_BOARDS} - 1")
foreach(i RANGE ${CRANE_SPEC_LAST_BOARD})
    string(JSON name GET "${CRANE_WIRE_JSON}" boards ${i} name)
    if(name STREQUAL CRANE_BOARD_NAME)
        string(JSON board_ring ERROR_VARIABLE no_ring GET "${CRANE_WIRE_JSON}" boards ${i} ring_ticks)
        if(NOT no_ring)
            set(CRANE_SPEC_RING_TICKS ${board_ring})
        endif()
    endif()
endforeach()
set(CRANE_MAX_TAPS "" CACHE STRING "Largest tap count a table may carry on this build (empty: wire.json build.max_taps)")
set(CRANE_RING_TICKS "" CACHE STRING "Input delay line length in ticks, a power of two (empty: wire.json build.ring_ticks)")
# An empty cache entry follows the spec (also after the spec changes); the normal variable shadows it.
if(CRANE_MAX_TAPS STREQUAL "")
    set(CRANE_MAX_TAPS ${CRANE_SPEC_MAX_TAPS})
endif()
if(CRANE_RING_TICKS STREQUAL "")
    set(CRANE_RING_TICKS ${CRANE_SPEC_RING_TICKS})
endif()
message(STATUS "crane: CRANE_MAX_TAPS=${CRANE_MAX_TAPS} CRANE_RING_TICKS=${CRANE_RING_TICKS}")

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Python3 REQUIRED COMPONENTS Interpreter)

enable_testing()
add_subdirectory(firmware)

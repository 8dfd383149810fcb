# QEMU mps2-an385 (Cortex-M3): the firmware crane_fw_mps2.elf and the semihosting self-test
# crane_fw_selftest.elf, registered with ctest (needs qemu-system-arm).

if(NOT CMAKE_C_COMPILER_ID STREQUAL "GNU" OR NOT CMAKE_SYSTEM_PROCESSOR STREQUAL "arm")
    message(FATAL_ERROR "The mps2-an385 port needs the arm-none-eabi toolchain: cmake --preset mps2-an385")
endif()

set(CRANE_XBEE_API_MODE 2 CACHE STRING "XBee API mode of the radio UART at boot: 1 or 2 (escaped, AP=2)")
if(NOT CRANE_XBEE_API_MODE MATCHES "^[12]$")
    message(FATAL_ERROR "CRANE_XBEE_API_MODE must be 1 or 2, not '${CRANE_XBEE_API_MODE}'")
endif()

# The telemetry queue: QEMU's board runs in the host's time, and a host busy elsewhere can
# hold it off for tens of milliseconds; 4 KB (about 130 samples of three axes, 0.65 s) rides that
# out where the default 256 bytes (8 samples) drop telemetry (the board has 4 MB of RAM).
target_compile_definitions(crane_core PUBLIC FW_TX_TELEM_BYTES=4096u)

set(MPS2_LD ${CMAKE_CURRENT_SOURCE_DIR}/mps2.ld)
set(MPS2_BOARD_SOURCES startup.c board.c slots.c)

function(crane_mps2_image name)
    add_executable(${name} ${MPS2_BOARD_SOURCES} ${ARGN})
    target_link_libraries(${name} PRIVATE crane_core)
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_options(${name} PRIVATE ${CRANE_WARNINGS})
    target_compile_definitions(${name} PRIVATE CRANE_XBEE_API_MODE=${CRANE_XBEE_API_MODE})
    target_link_options(${name} PRIVATE -T${MPS2_LD} -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map)
    set_target_properties(${name} PROPERTIES LINK_DEPENDS ${MPS2_LD})
    add_custom_command(TARGET ${name} POST_BUILD COMMAND ${CMAKE_SIZE} $<TARGET_FILE:${name}> VERBATIM)
endfunction()

crane_mps2_image(crane_fw_mps2 main.c)
crane_mps2_image(crane_fw_selftest selftest.c)

find_program(QEMU_SYSTEM_ARM qemu-system-arm)
find_program(TIMEOUT_PROGRAM timeout)
# -icount: the self-test checks time (the SysTick period, no overrun), so the guest's clock must
# not be the host's: with -icount shift=N the virtual clock advances 2^N ns per instruction
# executed, whatever the host's load. N = 6 (64 ns) is the smallest shift no faster than the
# board: the 25 MHz Cortex-M3 retires at most one instruction per 40 ns clock (N = 5, 32 ns,
# would be faster than the real CPU can be).
set(MPS2_SELFTEST_ICOUNT_SHIFT 6)
if(QEMU_SYSTEM_ARM AND TIMEOUT_PROGRAM)
    add_test(NAME mps2_selftest
        COMMAND ${TIMEOUT_PROGRAM} 60 ${QEMU_SYSTEM_ARM} -M mps2-an385 -display none -monitor none
                -icount shift=${MPS2_SELFTEST_ICOUNT_SHIFT}
                -semihosting-config enable=on,target=native -kernel $<TARGET_FILE:crane_fw_selftest>)
    # The result is QEMU's exit status: the self-test's SYS_EXIT_EXTENDED code (0 = all passed).
    set_tests_properties(mps2_selftest PROPERTIES TIMEOUT 90)
else()
    message(WARNING "qemu-system-arm or timeout not found: the mps2_selftest test will fail (run scripts/setup.sh)")
    add_test(NAME mps2_selftest_needs_qemu COMMAND ${CMAKE_COMMAND} -E false)
endif()

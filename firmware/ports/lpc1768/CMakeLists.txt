# mbed LPC1768 (Cortex-M3, 96 MHz): crane_fw_lpc1768.elf and the flashable crane_fw_lpc1768.bin.
# Needs the arm-none-eabi toolchain file (cmake --preset lpc1768).

if(NOT CMAKE_C_COMPILER_ID STREQUAL "GNU" OR NOT CMAKE_SYSTEM_PROCESSOR STREQUAL "arm")
    message(FATAL_ERROR "The lpc1768 port needs the arm-none-eabi toolchain: cmake --preset lpc1768")
endif()

set(CRANE_LPC1768_FLASH_MAX 16384 CACHE STRING "LPC1768 flash budget in bytes (code + rodata + data)")
set(CRANE_LPC1768_RAM_MAX 61440 CACHE STRING "LPC1768 RAM budget in bytes (data + bss + ahb_bss: 60 of the 64 KB of local and AHB SRAM; three axes' rings take 48)")

set(CRANE_XBEE_API_MODE 2 CACHE STRING "XBee API mode of the radio UART at boot: 1 or 2 (escaped, AP=2)")
if(NOT CRANE_XBEE_API_MODE MATCHES "^[12]$")
    message(FATAL_ERROR "CRANE_XBEE_API_MODE must be 1 or 2, not '${CRANE_XBEE_API_MODE}'")
endif()

set(LPC1768_LD ${CMAKE_CURRENT_SOURCE_DIR}/lpc1768.ld)
add_executable(crane_fw_lpc1768 startup.c board.c slots.c main.c)
target_link_libraries(crane_fw_lpc1768 PRIVATE crane_core)
target_include_directories(crane_fw_lpc1768 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(crane_fw_lpc1768 PRIVATE ${CRANE_WARNINGS})
target_compile_definitions(crane_fw_lpc1768 PRIVATE CRANE_XBEE_API_MODE=${CRANE_XBEE_API_MODE})
# The axes' rings are placed by main.c over both RAM regions (fw_port_t.rings), not inside g_dev.
target_compile_definitions(crane_core PUBLIC CRANE_RINGS_EXTERNAL=1)
target_link_options(crane_fw_lpc1768 PRIVATE -T${LPC1768_LD}
    -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/crane_fw_lpc1768.map)
set_target_properties(crane_fw_lpc1768 PROPERTIES LINK_DEPENDS ${LPC1768_LD})

set(LPC1768_BIN ${CMAKE_CURRENT_BINARY_DIR}/crane_fw_lpc1768.bin)
add_custom_command(TARGET crane_fw_lpc1768 POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E rm -f ${LPC1768_BIN}
    COMMAND ${CMAKE_SIZE} $<TARGET_FILE:crane_fw_lpc1768>
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/size_check.py $<TARGET_FILE:crane_fw_lpc1768>
            --size-tool ${CMAKE_SIZE} --flash-max ${CRANE_LPC1768_FLASH_MAX} --ram-max ${CRANE_LPC1768_RAM_MAX}
            --exclude .taps_slot_a,.taps_slot_b,.pair_slot_a,.pair_slot_b --delete-on-fail
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mbed_checksum.py $<TARGET_FILE:crane_fw_lpc1768>
            --objcopy ${CMAKE_OBJCOPY} --bin ${LPC1768_BIN}
    BYPRODUCTS ${LPC1768_BIN}
    COMMENT "LPC1768: size against the 16 KB flash / 60 KB RAM (local + AHB) budget, vector checksum, .bin"
    VERBATIM)

# The dome controller on an STM32F405 (Cortex-M4), and the same image for
# qemu's netduinoplus2 board with FACEDOME_EMULATION (no RCC ready waits,
# no pressure sensor).  After each link the size is printed, and the build
# fails if it is over the firmware's budget: 128 KiB flash, 32 KiB RAM
# (RAM = .data + .bss + the 4 KiB stack).
set(STM32_SOURCES startup.c clock.c usart.c hal_stm32.c main.c)
set(STM32_LD ${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld)
set(FLASH_BUDGET 131072)
set(RAM_BUDGET 32768)
target_compile_options(fw_core PRIVATE -Os)

foreach(variant hw qemu)
  if(variant STREQUAL "hw")
    set(name facedome-fw)
  else()
    set(name facedome-fw-qemu)
  endif()
  add_executable(${name} ${STM32_SOURCES})
  set_target_properties(${name} PROPERTIES SUFFIX ".elf"
    RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/stm32f4)
  target_link_libraries(${name} PRIVATE fw_core)
  target_compile_options(${name} PRIVATE ${FW_WARNINGS} -Os)
  if(variant STREQUAL "qemu")
    target_compile_definitions(${name} PRIVATE FACEDOME_EMULATION)
  endif()
  target_link_options(${name} PRIVATE -T${STM32_LD} -Wl,-Map=${CMAKE_BINARY_DIR}/stm32f4/${name}.map)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${STM32_LD})
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_COMMAND} -DSIZE=${CMAKE_SIZE} -DELF=$<TARGET_FILE:${name}>
            -DFLASH_BUDGET=${FLASH_BUDGET} -DRAM_BUDGET=${RAM_BUDGET}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_size.cmake
    COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${name}> ${CMAKE_BINARY_DIR}/stm32f4/${name}.bin
    VERBATIM)
endforeach()

# facedome controller firmware: one portable core, one folder per port.
#   cmake -S firmware -B build/firmware -G Ninja     (native port + tests)
#   cmake -S firmware -B build/stm32 -G Ninja -DFACEDOME_PORT=stm32f4 \
#         -DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi.cmake
#   (or, from the native build: cmake --build build/firmware --target stm32)
cmake_minimum_required(VERSION 3.20)
project(facedome_fw C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

set(FACEDOME_PORT "native" CACHE STRING "which port to build: native or stm32f4")

# tomllib is in the standard library from Python 3.11.
find_package(Python3 3.11 REQUIRED COMPONENTS Interpreter)

# The protocol tables come from the one schema, at build time.
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
add_custom_command(
  OUTPUT ${GEN_DIR}/proto_gen.h ${GEN_DIR}/proto_gen.c
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/protocol/generate.py
          --c-out ${GEN_DIR}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/protocol/commands.toml
          ${CMAKE_CURRENT_SOURCE_DIR}/protocol/generate.py
  COMMENT "Generating protocol tables from commands.toml")

set(FW_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

set(FW_CORE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/core/crc16.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/frame.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/command.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/ledbank.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/safety.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/send.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/shutdown.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/sequencer.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/exposure.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/pump.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/cantp.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/sim_host.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/fw.c
  ${GEN_DIR}/proto_gen.c)
set(FW_CORE_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/core ${CMAKE_CURRENT_SOURCE_DIR} ${GEN_DIR})

add_library(fw_core STATIC ${FW_CORE_SOURCES})
target_include_directories(fw_core PUBLIC ${FW_CORE_INCLUDES})
target_compile_options(fw_core PRIVATE ${FW_WARNINGS})

add_custom_target(proto_gen DEPENDS ${GEN_DIR}/proto_gen.h ${GEN_DIR}/proto_gen.c)
add_dependencies(fw_core proto_gen)

if(FACEDOME_PORT STREQUAL "native")
  # The simulator's test commands (sim_leak, sim_host_heartbeat) exist
  # only here; the simulated pneumatics are a library of their own.
  target_compile_definitions(fw_core PUBLIC FACEDOME_SIM_COMMANDS)
  add_library(fw_sim_plant STATIC ${CMAKE_CURRENT_SOURCE_DIR}/sim/plant.c)
  target_include_directories(fw_sim_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/sim)
  target_compile_options(fw_sim_plant PRIVATE ${FW_WARNINGS})
  target_link_libraries(fw_sim_plant PUBLIC m)

  # The core again, built for fuzzing: under ASan/UBSan where the compiler
  # has them, and with libFuzzer's coverage when asked (clang only).
  option(FACEDOME_LIBFUZZER "build the fuzz harness with clang's libFuzzer" OFF)
  include(CheckCSourceCompiles)
  set(CMAKE_REQUIRED_FLAGS "-fsanitize=address,undefined")
  set(CMAKE_REQUIRED_LINK_OPTIONS "-fsanitize=address,undefined")
  check_c_source_compiles("int main(void){return 0;}" FACEDOME_HAVE_SANITIZERS)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  set(FUZZ_FLAGS "")
  if(FACEDOME_HAVE_SANITIZERS)
    set(FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all)
  endif()
  if(FACEDOME_LIBFUZZER)
    list(APPEND FUZZ_FLAGS -fsanitize=fuzzer-no-link)
  endif()
  add_library(fw_core_fuzz STATIC ${FW_CORE_SOURCES})
  add_dependencies(fw_core_fuzz proto_gen)
  target_include_directories(fw_core_fuzz PUBLIC ${FW_CORE_INCLUDES})
  target_compile_definitions(fw_core_fuzz PUBLIC FACEDOME_SIM_COMMANDS)
  target_compile_options(fw_core_fuzz PUBLIC ${FUZZ_FLAGS})
  target_link_options(fw_core_fuzz PUBLIC ${FUZZ_FLAGS})

  add_subdirectory(ports/native)
  enable_testing()
  add_subdirectory(tests)

  # The stm32f4 image as a separate configure of this same tree, so that
  # one command builds both (skipped with a message without the toolchain).
  find_program(ARM_GCC arm-none-eabi-gcc)
  set(STM32_BUILD_DIR ${CMAKE_BINARY_DIR}/../stm32 CACHE PATH "build folder of the stm32f4 port")
  if(ARM_GCC)
    add_custom_target(stm32
      COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR} -B ${STM32_BUILD_DIR} -G ${CMAKE_GENERATOR}
              -DFACEDOME_PORT=stm32f4 -DCMAKE_BUILD_TYPE=MinSizeRel
              -DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/arm-none-eabi.cmake
      COMMAND ${CMAKE_COMMAND} --build ${STM32_BUILD_DIR}
      USES_TERMINAL
      COMMENT "Building the stm32f4 port in ${STM32_BUILD_DIR}")
  else()
    add_custom_target(stm32
      COMMAND ${CMAKE_COMMAND} -E echo "arm-none-eabi-gcc not found: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"
      COMMAND ${CMAKE_COMMAND} -E false)
  endif()
else()
  add_subdirectory(ports/${FACEDOME_PORT})
endif()

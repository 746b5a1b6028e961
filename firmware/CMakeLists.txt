# facedome controller firmware: one portable core, one folder per port.
#   cmake -S firmware -B build/firmware -G Ninja     (native port + tests)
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
  ${CMAKE_CURRENT_SOURCE_DIR}/core/sequencer.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/fw.c
  ${GEN_DIR}/proto_gen.c)
set(FW_CORE_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/core ${CMAKE_CURRENT_SOURCE_DIR} ${GEN_DIR})

add_library(fw_core STATIC ${FW_CORE_SOURCES})
target_include_directories(fw_core PUBLIC ${FW_CORE_INCLUDES})
target_compile_options(fw_core PRIVATE ${FW_WARNINGS})

add_custom_target(proto_gen DEPENDS ${GEN_DIR}/proto_gen.h ${GEN_DIR}/proto_gen.c)
add_dependencies(fw_core proto_gen)

if(FACEDOME_PORT STREQUAL "native")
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
  target_compile_options(fw_core_fuzz PUBLIC ${FUZZ_FLAGS})
  target_link_options(fw_core_fuzz PUBLIC ${FUZZ_FLAGS})

  add_subdirectory(ports/native)
  enable_testing()
  add_subdirectory(tests)
else()
  add_subdirectory(ports/${FACEDOME_PORT})
endif()

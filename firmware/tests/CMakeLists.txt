# Unit tests of the portable core, with cmocka and a fake HAL whose clock
# the test sets: every event can be checked at its exact tick.
find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)
find_library(CMOCKA_LIBRARY cmocka REQUIRED)

add_library(fake_hal STATIC fake_hal.c)
target_link_libraries(fake_hal PUBLIC fw_core fw_sim_plant)

foreach(t crc16 frame command sequencer safety pump exposure cantp vtime)
  add_executable(test_${t} test_${t}.c)
  target_include_directories(test_${t} PRIVATE ${CMOCKA_INCLUDE_DIR})
  target_link_libraries(test_${t} PRIVATE fake_hal ${CMOCKA_LIBRARY})
  target_compile_options(test_${t} PRIVATE -Wall -Wextra)
  add_test(NAME ${t} COMMAND test_${t})
endforeach()
# Virtual time: the native port's clock rule, on the fake HAL.
target_sources(test_vtime PRIVATE ${CMAKE_SOURCE_DIR}/ports/native/vclock.c)
target_include_directories(test_vtime PRIVATE ${CMAKE_SOURCE_DIR}/ports/native)

# Fuzzing the whole receive path (parser, dispatch, handlers, sequencer)
# against fw_core_fuzz (see the top-level CMakeLists).  With clang and
# -DFACEDOME_LIBFUZZER=ON it is a libFuzzer target; otherwise a bounded
# built-in driver mutates valid frames.  ctest runs a bounded number.
if(FACEDOME_LIBFUZZER)
  add_executable(fuzz_rx fuzz_rx.c fake_hal.c)
  target_compile_options(fuzz_rx PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(fuzz_rx PRIVATE -fsanitize=fuzzer)
  add_test(NAME fuzz_rx COMMAND fuzz_rx -runs=200000 -seed=1)
else()
  add_executable(fuzz_rx fuzz_rx.c fuzz_driver.c fake_hal.c)
  add_test(NAME fuzz_rx COMMAND fuzz_rx 20000)
endif()
target_link_libraries(fuzz_rx PRIVATE fw_core_fuzz fw_sim_plant)

# A libFuzzer build beside the default one whenever clang is installed,
# whatever compiler configured this tree: clang compiles the same sources
# straight into one coverage-guided binary, and ctest runs it bounded.
find_program(CLANG_FOR_FUZZ NAMES clang clang-16 clang-15 clang-14)
if(CLANG_FOR_FUZZ AND NOT FACEDOME_LIBFUZZER)
  set(LF_SOURCES ${FW_CORE_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_rx.c
      ${CMAKE_CURRENT_SOURCE_DIR}/fake_hal.c ${CMAKE_SOURCE_DIR}/sim/plant.c)
  set(LF_INCLUDES)
  foreach(d ${FW_CORE_INCLUDES} ${CMAKE_SOURCE_DIR}/sim)
    list(APPEND LF_INCLUDES -I${d})
  endforeach()
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/fuzz_rx_lf
    COMMAND ${CLANG_FOR_FUZZ} -std=c11 -g -O1 -DFACEDOME_SIM_COMMANDS
            -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
            ${LF_INCLUDES} ${LF_SOURCES} -lm -o ${CMAKE_CURRENT_BINARY_DIR}/fuzz_rx_lf
    DEPENDS ${LF_SOURCES} proto_gen
    COMMENT "Building the libFuzzer harness with ${CLANG_FOR_FUZZ}")
  add_custom_target(fuzz_rx_libfuzzer ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_rx_lf)
  add_test(NAME fuzz_rx_libfuzzer
           COMMAND ${CMAKE_CURRENT_BINARY_DIR}/fuzz_rx_lf -runs=100000 -seed=1 -max_len=512)
  set_tests_properties(fuzz_rx_libfuzzer PROPERTIES TIMEOUT 300)
endif()

# Unit tests of the portable core, with cmocka and a fake HAL whose clock
# the test sets: every event can be checked at its exact tick.
find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)
find_library(CMOCKA_LIBRARY cmocka REQUIRED)

add_library(fake_hal STATIC fake_hal.c)
target_link_libraries(fake_hal PUBLIC fw_core)

foreach(t crc16 frame command sequencer safety)
  add_executable(test_${t} test_${t}.c)
  target_include_directories(test_${t} PRIVATE ${CMOCKA_INCLUDE_DIR})
  target_link_libraries(test_${t} PRIVATE fake_hal ${CMOCKA_LIBRARY})
  target_compile_options(test_${t} PRIVATE -Wall -Wextra)
  add_test(NAME ${t} COMMAND test_${t})
endforeach()

# Fuzzing the whole receive path (parser, dispatch, handlers, sequencer)
# against fw_core_fuzz (see the top-level CMakeLists).  With clang and
# -DFACEDOME_LIBFUZZER=ON it is a libFuzzer target; otherwise a bounded
# built-in driver mutates valid frames.  ctest runs a bounded number.
if(FACEDOME_LIBFUZZER)
  add_executable(fuzz_rx fuzz_rx.c fake_hal.c)
  target_link_options(fuzz_rx PRIVATE -fsanitize=fuzzer)
  add_test(NAME fuzz_rx COMMAND fuzz_rx -runs=200000 -seed=1)
else()
  add_executable(fuzz_rx fuzz_rx.c fuzz_driver.c fake_hal.c)
  add_test(NAME fuzz_rx COMMAND fuzz_rx 20000)
endif()
target_link_libraries(fuzz_rx PRIVATE fw_core_fuzz)

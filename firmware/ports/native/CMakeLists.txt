# The firmware as a POSIX process: the simulators and the host tests talk
# to it over a pseudo-terminal exactly as they would over a USB serial port.
add_executable(facedome-fw main.c hal_native.c pty_link.c slcan.c exposure_in.c vclock.c)
target_link_libraries(facedome-fw PRIVATE fw_core fw_sim_plant)
target_compile_options(facedome-fw PRIVATE ${FW_WARNINGS})
target_compile_definitions(facedome-fw PRIVATE _GNU_SOURCE)
# The Makefile and the host tests expect build/firmware/native/facedome-fw.
set_target_properties(facedome-fw PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/native)

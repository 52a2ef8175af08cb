# lapsph_app: scene files, the session, the loop, outputs, devices; and the lapsph executable.
# nlohmann/json in scene_json.cpp; OpenIGTLink in igtl_device.cpp.
add_library(lapsph_app STATIC
  haptic_watchdog.cpp haptics.cpp loop.cpp mask_study.cpp output_files.cpp output_frames.cpp output_instruments.cpp output_probes.cpp
  output_thread.cpp igtl_device.cpp instructor_report.cpp task.cpp tradeoff.cpp
  output_summary.cpp output_vtk.cpp progress.cpp report.cpp scene_json.cpp session.cpp)
target_include_directories(lapsph_app PUBLIC ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(lapsph_app PUBLIC lapsph_render lapsph_build PRIVATE nlohmann_json::nlohmann_json ${OPENIGTLINK_LIBRARY})
set_source_files_properties(igtl_device.cpp PROPERTIES INCLUDE_DIRECTORIES "${OpenIGTLink_INCLUDE_DIRS}")
if(LAPSPH_FUZZ)
  target_compile_options(lapsph_app PRIVATE -fsanitize=fuzzer-no-link)  # coverage for tests/fuzz
endif()

add_executable(lapsph main.cpp)
target_link_libraries(lapsph PRIVATE lapsph_app)
# at the top of the build folder (build/lapsph), where the README and tools/ run it
set_target_properties(lapsph PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

find_package(GTest REQUIRED)
include(GoogleTest)

set(LAPSPH_TESTS
  test_scene_parse
  test_sampling
  test_build_model
  test_loop
  test_free_motion
  test_determinism
  test_output
  test_cli
  test_kernels
  test_materials
  test_elasticity
  test_cantilever
  test_energy
  test_extremes
  test_volume
  test_surface
  test_dicom
  test_mesh
  test_prepare
  test_render
  test_contact
  test_contact_slow
)
foreach(t ${LAPSPH_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE lapsph_core GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${t} PRIVATE
    LAPSPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LAPSPH_EXE="$<TARGET_FILE:lapsph>")
  # the cantilever solves are long dynamic relaxations: labelled slow, and left out of the sanitizer
  # run (they exercise the same code as the fast elasticity tests, 50x slower under ASan)
  set(labels fast)
  if(t STREQUAL "test_cantilever" OR t STREQUAL "test_contact_slow")
    set(labels slow)
  endif()
  gtest_discover_tests(${t} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${labels} TIMEOUT 600)
endforeach()
add_dependencies(test_cli lapsph)
target_link_libraries(test_volume PRIVATE ZLIB::ZLIB)

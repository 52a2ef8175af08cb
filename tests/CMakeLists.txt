find_package(GTest REQUIRED)
include(GoogleTest)

# The engine's own tests link lapsph_engine alone: they build and run in the LAPSPH_ENGINE_ONLY
# configuration, without EGL, GDCM, assimp or OpenCV (.ci/run checks that).
set(LAPSPH_ENGINE_TESTS test_kernels test_materials test_spatial_grid test_engine_step test_thread_pool)
set(LAPSPH_TESTS
  test_scene_parse
  test_sampling
  test_build_model
  test_loop
  test_realtime
  test_free_motion
  test_determinism
  test_output
  test_cli
  test_session
  test_elasticity
  test_cantilever
  test_energy
  test_extremes
  test_split
  test_settle
  test_volume
  test_surface
  test_dicom
  test_mesh
  test_prepare
  test_render
  test_contact
  test_contact_slow
  test_tradeoff
  test_task
  test_report
  test_igtl
  test_scenarios
  test_uniaxial
)
foreach(t ${LAPSPH_ENGINE_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE lapsph_engine GTest::gtest_main)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${t} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS fast TIMEOUT 600)
endforeach()
if(LAPSPH_ENGINE_ONLY)
  return()
endif()

foreach(t ${LAPSPH_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE lapsph_app GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${t} PRIVATE
    LAPSPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LAPSPH_EXE="$<TARGET_FILE:lapsph>")
  # the cantilever solves are long dynamic relaxations: labelled slow, and left out of the sanitizer
  # run (they exercise the same code as the fast elasticity tests, 50x slower under ASan)
  set(labels fast)
  if(t STREQUAL "test_cantilever" OR t STREQUAL "test_contact_slow" OR t STREQUAL "test_tradeoff" OR t STREQUAL "test_scenarios")
    set(labels slow)
  endif()
  gtest_discover_tests(${t} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${labels} TIMEOUT 600)
endforeach()
add_dependencies(test_cli lapsph)
add_dependencies(test_tradeoff lapsph)
add_dependencies(test_uniaxial lapsph)
target_link_libraries(test_volume PRIVATE ZLIB::ZLIB)
# the OpenIGTLink client (3D Slicer's side of the link)
target_include_directories(test_igtl SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
target_link_libraries(test_igtl PRIVATE ${OPENIGTLINK_LIBRARY})

add_subdirectory(fuzz)

# Fuzz harnesses (tests/fuzz/README.md). With LAPSPH_FUZZ (clang) libFuzzer drives them (tools/fuzz.sh);
# otherwise replay_main.cpp runs them over files. Either way each replays its seeds as a test: the
# shipped files where they fit (scenes, CT slices), and corpus/<harness>/.
set(seeds_scene ${PROJECT_SOURCE_DIR}/assets/scenes)
set(seeds_dicom ${PROJECT_SOURCE_DIR}/tests/data/totalseg-ct-dicom/slices)
foreach(name scene volume dicom mesh model_file recording)
  set(f fuzz_${name})
  set(seeds ${seeds_${name}})  # the shipped files, then corpus/: small seeds and inputs that once failed
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    list(APPEND seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  endif()
  if(LAPSPH_FUZZ)
    add_executable(${f} ${f}.cpp)
    target_link_options(${f} PRIVATE -fsanitize=fuzzer)
    add_test(NAME Fuzz.${name}.SeedsRunClean COMMAND ${f} -runs=0 ${seeds})
  else()
    add_executable(${f} ${f}.cpp replay_main.cpp)
    add_test(NAME Fuzz.${name}.SeedsRunClean COMMAND ${f} ${seeds})
  endif()
  target_link_libraries(${f} PRIVATE lapsph_app)
  target_include_directories(${f} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(Fuzz.${name}.SeedsRunClean PROPERTIES LABELS fast TIMEOUT 300)
endforeach()

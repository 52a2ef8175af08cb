# lapsph_organ: CT, DICOM and meshes to particles, surfaces and skin weights. GDCM in dicom_io.cpp,
# assimp in mesh_io.cpp, zlib in volume_io.cpp and model_file.cpp; GDCM and assimp decode in a child
# process (isolate.cpp).
add_library(lapsph_organ STATIC
  decimate.cpp dicom_io.cpp isolate.cpp mesh_io.cpp model_file.cpp organ_sampling.cpp prepare.cpp segment.cpp surface.cpp
  volume_io.cpp voxelize.cpp)
target_link_libraries(lapsph_organ PUBLIC lapsph_engine PRIVATE ZLIB::ZLIB gdcmMSFF assimp::assimp)
if(LAPSPH_FUZZ)
  target_compile_options(lapsph_organ PRIVATE -fsanitize=fuzzer-no-link)  # coverage for tests/fuzz
endif()

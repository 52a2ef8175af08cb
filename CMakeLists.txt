cmake_minimum_required(VERSION 3.25)
project(lapsph VERSION 0.1.0 LANGUAGES CXX)

# Release is the default; -DLAPSPH_SANITIZE=ON (or the "asan" preset) gives an ASan+UBSan build.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(LAPSPH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(LAPSPH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LAPSPH_BUILD_BENCH "Build the Google Benchmark programs" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# The dependency set is settled here, before every library is used (see README, "Dependencies").
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(assimp REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(Bullet REQUIRED)
# Debian's BulletConfig gives a relative include path; find the headers themselves
find_path(BULLET_HEADER_DIR btBulletCollisionCommon.h PATH_SUFFIXES bullet REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
set(GDCM_SKIP_USE_VTK ON)  # the C++ libraries only
find_package(GDCM REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)  # OpenGL and EGL entry points (Debian's GLEW is GLX-only)

add_compile_options(-Wall -Wextra)
if(LAPSPH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

configure_file(include/lapsph/version.h.in ${CMAKE_BINARY_DIR}/generated/lapsph/version.h @ONLY)

add_library(lapsph_core STATIC
  src/build_contact.cpp
  src/build_model.cpp
  src/camera.cpp
  src/constraints.cpp
  src/contact.cpp
  src/contact_grid.cpp
  src/controls.cpp
  src/decimate.cpp
  src/dicom_io.cpp
  src/elastic_precompute.cpp
  src/elasticity.cpp
  src/error.cpp
  src/external_forces.cpp
  src/gl_context.cpp
  src/haptics.cpp
  src/hourglass.cpp
  src/image_io.cpp
  src/instrument.cpp
  src/instrument_pose.cpp
  src/integrate.cpp
  src/kernels.cpp
  src/mask_study.cpp
  src/loop.cpp
  src/materials.cpp
  src/mesh_io.cpp
  src/model_file.cpp
  src/organ_sampling.cpp
  src/output_files.cpp
  src/output_frames.cpp
  src/output_instruments.cpp
  src/output_probes.cpp
  src/output_summary.cpp
  src/output_vtk.cpp
  src/prepare.cpp
  src/progress.cpp
  src/renderer.cpp
  src/report.cpp
  src/rigid_world.cpp
  src/sampling.cpp
  src/scene_json.cpp
  src/segment.cpp
  src/skinning.cpp
  src/stability.cpp
  src/state.cpp
  src/surface.cpp
  src/step.cpp
  src/threads.cpp
  src/volume_io.cpp
  src/voxelize.cpp
)
target_include_directories(lapsph_core PUBLIC include ${CMAKE_BINARY_DIR}/generated)
target_include_directories(lapsph_core SYSTEM PRIVATE ${BULLET_HEADER_DIR})
target_compile_definitions(lapsph_core PRIVATE ${BULLET_DEFINITIONS})
target_link_libraries(lapsph_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE BulletCollision LinearMath nlohmann_json::nlohmann_json ZLIB::ZLIB gdcmMSFF assimp::assimp PkgConfig::EPOXY ${OpenCV_LIBS})
target_compile_definitions(lapsph_core PRIVATE LAPSPH_BUILD_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")

add_executable(lapsph src/main.cpp)
target_link_libraries(lapsph PRIVATE lapsph_core)
# an installed lapsph finds its shaders at <prefix>/share/lapsph/shaders (default_shader_dir)
install(TARGETS lapsph RUNTIME DESTINATION bin)
install(DIRECTORY shaders/ DESTINATION share/lapsph/shaders)

if(LAPSPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LAPSPH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

cmake_minimum_required(VERSION 3.25)
project(lapsph VERSION 0.1.0 LANGUAGES CXX)

# Release is the default; -DLAPSPH_SANITIZE=ON (tools/build.sh asan) gives an ASan+UBSan build.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(LAPSPH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# ThreadSanitizer, for the engine's threaded code (tools/test-engine.sh builds the engine-only tests with it)
option(LAPSPH_TSAN "Build with ThreadSanitizer" OFF)
option(LAPSPH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LAPSPH_BUILD_BENCH "Build the Google Benchmark programs" ON)
# clang only: coverage instrumentation of the readers (src/organ, src/app) and the harnesses of
# tests/fuzz linked with libFuzzer; the physics is left uninstrumented, so the sanitizer tests run fast
option(LAPSPH_FUZZ "Build the fuzz harnesses with libFuzzer (clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(LAPSPH_ENGINE_ONLY "Build only the physics engine and its tests (Eigen and Bullet; no EGL, GDCM, assimp or OpenCV)" OFF)

add_compile_options(-Wall -Wextra)
# The SPH loops are written for SIMD (padded 4-vectors, README "Benchmarks"): compile for the
# machine that runs them. Results are bit-identical for a build, not across builds for different CPUs.
option(LAPSPH_NATIVE "Compile for this machine's CPU (-march=native)" ON)
if(LAPSPH_NATIVE)
  add_compile_options(-march=native)
endif()
if(LAPSPH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(LAPSPH_TSAN)
  if(LAPSPH_SANITIZE)
    message(FATAL_ERROR "LAPSPH_TSAN and LAPSPH_SANITIZE cannot be combined (ThreadSanitizer excludes AddressSanitizer)")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(LAPSPH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "LAPSPH_FUZZ needs clang (CXX=clang++): libFuzzer is part of it")
  endif()
endif()

# The dependency set is settled here, before every library is used (see README, "Dependencies").
# The engine's: Eigen, threads, and Bullet (behind src/engine/rigid_world.cpp alone).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(Bullet REQUIRED)
# Debian's BulletConfig gives a relative include path; find the headers themselves
find_path(BULLET_HEADER_DIR btBulletCollisionCommon.h PATH_SUFFIXES bullet REQUIRED)
if(NOT LAPSPH_ENGINE_ONLY)
  find_package(nlohmann_json 3.9 REQUIRED)
  find_package(assimp REQUIRED)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
  find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
  find_package(ZLIB REQUIRED)
  set(GDCM_SKIP_USE_VTK ON)  # the C++ libraries only
  find_package(GDCM REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)  # OpenGL and EGL entry points (Debian's GLEW is GLX-only)
  # OpenIGTLink (libopenigtlink-dev): Debian's config sets variables, no target
  find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
  find_library(OPENIGTLINK_LIBRARY OpenIGTLink HINTS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
endif()

configure_file(include/lapsph/version.h.in ${CMAKE_BINARY_DIR}/generated/lapsph/version.h @ONLY)

# One target per folder of src/; each folder's README says what it may depend on, and the
# top-level README draws the arrows. Headers follow the same split under include/lapsph/.
add_subdirectory(src/engine)
if(NOT LAPSPH_ENGINE_ONLY)
  add_subdirectory(src/organ)
  add_subdirectory(src/build)
  add_subdirectory(src/render)
  add_subdirectory(src/app)
  # an installed lapsph finds its shaders at <prefix>/share/lapsph/shaders (default_shader_dir)
  install(TARGETS lapsph RUNTIME DESTINATION bin)
  install(DIRECTORY shaders/ DESTINATION share/lapsph/shaders)
endif()

if(LAPSPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LAPSPH_BUILD_BENCH AND NOT LAPSPH_ENGINE_ONLY)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests/bench)
endif()

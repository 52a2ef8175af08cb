# lapsph_render: off-screen frames. EGL and OpenGL (through epoxy) in gl_context.cpp and
# renderer.cpp, OpenCV in image_io.cpp.
add_library(lapsph_render STATIC camera.cpp gl_context.cpp image_io.cpp renderer.cpp)
target_link_libraries(lapsph_render PUBLIC lapsph_build PRIVATE PkgConfig::EPOXY ${OpenCV_LIBS})
target_compile_definitions(lapsph_render PRIVATE LAPSPH_BUILD_SHADER_DIR="${PROJECT_SOURCE_DIR}/shaders")

# lapsph_engine: the step and its stages. Eigen and threads; Bullet only inside rigid_world.cpp.
add_library(lapsph_engine STATIC
  constraints.cpp contact.cpp contact_grid.cpp controls.cpp elasticity.cpp error.cpp external_forces.cpp force_probes.cpp grasp.cpp
  haptics.cpp hourglass.cpp instrument_pose.cpp integrate.cpp kernels.cpp materials.cpp mesh.cpp rigid_world.cpp
  settle.cpp skinning.cpp spatial_grid.cpp stability.cpp state.cpp step.cpp threads.cpp volume_solve.cpp)
target_include_directories(lapsph_engine PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(lapsph_engine PUBLIC Eigen3::Eigen Threads::Threads PRIVATE BulletCollision LinearMath)
set_source_files_properties(rigid_world.cpp PROPERTIES COMPILE_OPTIONS "-isystem;${BULLET_HEADER_DIR}" COMPILE_DEFINITIONS "${BULLET_DEFINITIONS}")

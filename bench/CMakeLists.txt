add_executable(bench_step bench_step.cpp)
target_link_libraries(bench_step PRIVATE lapsph_core benchmark::benchmark)
add_executable(bench_elasticity bench_elasticity.cpp)
target_link_libraries(bench_elasticity PRIVATE lapsph_core benchmark::benchmark)

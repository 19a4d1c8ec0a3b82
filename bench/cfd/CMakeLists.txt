# CFD-DEM benchmarks: the factorial of contact parameters against Table 5.1, and the full spouted bed's speed.
add_executable(bench_cfd_factorial factorial.cpp)
target_link_libraries(bench_cfd_factorial PRIVATE cfd)
if(TARGET CLI11::CLI11)
  target_link_libraries(bench_cfd_factorial PRIVATE CLI11::CLI11)
endif()
target_compile_definitions(bench_cfd_factorial PRIVATE COR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

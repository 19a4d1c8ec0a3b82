# DEM benchmarks: the cost of one DEM step of a settled bed.
add_executable(bench_dem_step step_speed.cpp)
target_link_libraries(bench_dem_step PRIVATE dem)

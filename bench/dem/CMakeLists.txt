# DEM benchmarks: the cost of one DEM step of a settled bed.
add_executable(bench_dem_step step_speed.cpp)
target_link_libraries(bench_dem_step PRIVATE dem)
# DEM cost against particle count (1e3-1e5, 1 and 2 threads) and memory per particle.
add_executable(bench_dem_scaling scaling.cpp)
target_link_libraries(bench_dem_scaling PRIVATE dem)

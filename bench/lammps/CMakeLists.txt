# LAMMPS benchmarks (bench/lammps/peer_settle.sh): the bundled DEM's first-overlap e for comparison.
add_executable(bench_dem_first_overlap_e dem_first_overlap_e.cpp)
target_link_libraries(bench_dem_first_overlap_e PRIVATE dem cor_common)

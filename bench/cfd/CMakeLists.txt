# CFD-DEM benchmarks: the factorial of contact parameters against Table 5.1, the full spouted bed's gas step
# and the coupling's deposit and forces on the settled full bed.
function(cor_cfd_bench name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cfd)
  if(TARGET CLI11::CLI11)
    target_link_libraries(${name} PRIVATE CLI11::CLI11)
  endif()
  target_compile_definitions(${name} PRIVATE COR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()
cor_cfd_bench(bench_cfd_factorial factorial.cpp)
cor_cfd_bench(bench_cfd_gas_step gas_step.cpp)
cor_cfd_bench(bench_cfd_coupling coupling_step.cpp)

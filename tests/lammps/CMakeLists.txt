# The LAMMPS styles through cor-lammps under mpirun (1 and 2 ranks, oversubscribed; as root mpirun needs
# --allow-run-as-root). Built only with the lammps module.
if(TARGET cor-lammps)
  cor_add_test(test_lammps SOURCES test_lammps.cpp LIBS dem fitting cor_common)
  target_compile_definitions(test_lammps PRIVATE COR_LAMMPS_EXE="$<TARGET_FILE:cor-lammps>"
                             COR_MPIEXEC="${COR_MPIEXEC}")
endif()

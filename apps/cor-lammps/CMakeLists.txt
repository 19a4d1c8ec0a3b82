# cor-lammps: Debian's LAMMPS with the cor styles registered at start-up, a drop-in for `lmp` (docs/lammps.md).
add_executable(cor-lammps main.cpp)
target_link_libraries(cor-lammps PRIVATE cor_lammps_styles)  # LAMMPS and MPI come with it

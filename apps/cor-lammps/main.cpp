// cor-lammps: LAMMPS (the installed liblammps) with pair_style gran/cor, fix wall/gran/cor and cor_summary
// registered before the input is read; the command line is LAMMPS's own (`cor-lammps -in in.lammps`,
// `mpirun -np 64 cor-lammps -in in.lammps`). Errors in the deck are LAMMPS's: message and exit status 1.
#include <mpi.h>

#include "cor/lammps/styles.hpp"
#include "input.h"
#include "lammps.h"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  auto* lmp = new LAMMPS_NS::LAMMPS(argc, argv, MPI_COMM_WORLD);
  cor::lammps::register_styles(lmp);
  lmp->input->file();
  delete lmp;
  MPI_Barrier(MPI_COMM_WORLD);
  MPI_Finalize();
  return 0;
}

// Tests of the coupled run's HDF5 + XDMF snapshots.

// HDF5 + XDMF snapshots of the coupled run (gas fields and particles).

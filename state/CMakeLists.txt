# state/: the per-step state file (HDF5 + XDMF + CSV) written by the solver
# and read by render/ and report/.

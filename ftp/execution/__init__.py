"""Running a trajectory: the redundancy-resolution law, the eq. (8) executor, failure injection."""

"""`hybridpos bench ...`: speed and accuracy benchmarks; each module returns a dict of measured figures."""

"""The machinery that runs, records and compares the experiments (see :mod:`benchmarks`)."""

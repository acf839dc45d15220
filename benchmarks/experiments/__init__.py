"""The experiments: one module per benchmark (see :mod:`benchmarks`)."""

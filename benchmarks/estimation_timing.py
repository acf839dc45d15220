"""The old path of :mod:`benchmarks.experiments.estimation_timing`
(``python -m benchmarks.estimation_timing`` and ``benchmarks.estimation_timing``
keep working): importing it gives that module itself."""

import sys

if __name__ == "__main__":
    from benchmarks.experiments.estimation_timing import main

    main()
else:
    from benchmarks.experiments import estimation_timing as _moved

    sys.modules[__name__] = _moved

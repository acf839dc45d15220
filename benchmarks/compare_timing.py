"""The old path of :mod:`benchmarks.harness.compare_timing`
(``python -m benchmarks.compare_timing`` and ``benchmarks.compare_timing``
keep working): importing it gives that module itself."""

import sys

if __name__ == "__main__":
    from benchmarks.harness.compare_timing import main

    sys.exit(main())
else:
    from benchmarks.harness import compare_timing as _moved

    sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.harness.compare_records`
(``python -m benchmarks.compare_records`` and ``benchmarks.compare_records``
keep working): importing it gives that module itself."""

import sys

if __name__ == "__main__":
    from benchmarks.harness.compare_records import main

    sys.exit(main())
else:
    from benchmarks.harness import compare_records as _moved

    sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.harness.results_pages`
(``python -m benchmarks.results_pages`` and ``benchmarks.results_pages``
keep working): importing it gives that module itself."""

import sys

if __name__ == "__main__":
    from benchmarks.harness.results_pages import main

    sys.exit(main())
else:
    from benchmarks.harness import results_pages as _moved

    sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.harness.report_summary`
(``python -m benchmarks.report_summary`` and ``benchmarks.report_summary``
keep working): importing it gives that module itself."""

import sys

if __name__ == "__main__":
    from benchmarks.harness.report_summary import main

    sys.exit(main())
else:
    from benchmarks.harness import report_summary as _moved

    sys.modules[__name__] = _moved

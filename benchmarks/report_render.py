"""The old path of :mod:`benchmarks.harness.report_render`: importing it gives that module itself."""

import sys

from benchmarks.harness import report_render as _moved

sys.modules[__name__] = _moved

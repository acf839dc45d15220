"""The old path of :mod:`benchmarks.harness.report`: importing it gives that module itself."""

import sys

from benchmarks.harness import report as _moved

sys.modules[__name__] = _moved

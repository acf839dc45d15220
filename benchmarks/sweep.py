"""The old path of :mod:`benchmarks.harness.sweep`: importing it gives that module itself."""

import sys

from benchmarks.harness import sweep as _moved

sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.harness.runner`: importing it gives that module itself."""

import sys

from benchmarks.harness import runner as _moved

sys.modules[__name__] = _moved

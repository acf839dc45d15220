"""The old path of :mod:`benchmarks.harness._est`: importing it gives that module itself."""

import sys

from benchmarks.harness import _est as _moved

sys.modules[__name__] = _moved

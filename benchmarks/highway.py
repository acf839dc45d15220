"""The old path of :mod:`benchmarks.experiments.highway`: importing it gives that module itself."""

import sys

from benchmarks.experiments import highway as _moved

sys.modules[__name__] = _moved

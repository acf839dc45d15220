"""The old path of :mod:`benchmarks.experiments.robustness`: importing it gives that module itself."""

import sys

from benchmarks.experiments import robustness as _moved

sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.experiments.mu_tracking`: importing it gives that module itself."""

import sys

from benchmarks.experiments import mu_tracking as _moved

sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.experiments.mu_calibration`: importing it gives that module itself."""

import sys

from benchmarks.experiments import mu_calibration as _moved

sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.experiments.env_timing`: importing it gives that module itself."""

import sys

from benchmarks.experiments import env_timing as _moved

sys.modules[__name__] = _moved

"""The old path of :mod:`benchmarks.experiments.vehicle_core`: importing it gives that module itself."""

import sys

from benchmarks.experiments import vehicle_core as _moved

sys.modules[__name__] = _moved

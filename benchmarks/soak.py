"""The old path of :mod:`benchmarks.experiments.soak`: importing it gives that module itself."""

import sys

from benchmarks.experiments import soak as _moved

sys.modules[__name__] = _moved

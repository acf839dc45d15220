"""The old path of :mod:`benchmarks.experiments.following`: importing it gives that module itself."""

import sys

from benchmarks.experiments import following as _moved

sys.modules[__name__] = _moved

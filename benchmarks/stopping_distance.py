"""The old path of :mod:`benchmarks.experiments.stopping_distance`: importing it gives that module itself."""

import sys

from benchmarks.experiments import stopping_distance as _moved

sys.modules[__name__] = _moved

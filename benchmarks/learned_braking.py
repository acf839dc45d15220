"""The old path of :mod:`benchmarks.experiments.learned_braking`: importing it gives that module itself."""

import sys

from benchmarks.experiments import learned_braking as _moved

sys.modules[__name__] = _moved

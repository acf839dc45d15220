"""The old path of :mod:`benchmarks.experiments.decision_params`: importing it gives that module itself."""

import sys

from benchmarks.experiments import decision_params as _moved

sys.modules[__name__] = _moved

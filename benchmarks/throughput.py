"""The old path of :mod:`benchmarks.experiments.throughput`: importing it gives that module itself."""

import sys

from benchmarks.experiments import throughput as _moved

sys.modules[__name__] = _moved

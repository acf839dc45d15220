"""The old path of :mod:`benchmarks.harness._common`: importing it gives that module itself."""

import sys

from benchmarks.harness import _common as _moved

sys.modules[__name__] = _moved

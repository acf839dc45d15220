"""Deprecated path: ``friction_env.params`` is :mod:`friction_env.physics.params` (this alias goes in 0.3)."""

import importlib
import sys
import warnings

warnings.warn("friction_env.params moved to friction_env.physics.params; import it from there",
              DeprecationWarning, stacklevel=2)
sys.modules[__name__] = importlib.import_module("friction_env.physics.params")

"""Deprecated path: ``friction_env.road`` is :mod:`friction_env.physics.road` (this alias goes in 0.3)."""

import importlib
import sys
import warnings

warnings.warn("friction_env.road moved to friction_env.physics.road; import it from there",
              DeprecationWarning, stacklevel=2)
sys.modules[__name__] = importlib.import_module("friction_env.physics.road")

"""Deprecated path: ``friction_env.profiles`` is :mod:`friction_env.physics.profiles` (this alias goes in 0.3)."""

import importlib
import sys
import warnings

warnings.warn("friction_env.profiles moved to friction_env.physics.profiles; import it from there",
              DeprecationWarning, stacklevel=2)
sys.modules[__name__] = importlib.import_module("friction_env.physics.profiles")

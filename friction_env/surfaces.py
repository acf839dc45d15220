"""Deprecated path: ``friction_env.surfaces`` is :mod:`friction_env.physics.surfaces` (this alias goes in 0.3)."""

import importlib
import sys
import warnings

warnings.warn("friction_env.surfaces moved to friction_env.physics.surfaces; import it from there",
              DeprecationWarning, stacklevel=2)
sys.modules[__name__] = importlib.import_module("friction_env.physics.surfaces")

"""``python -m friction_env`` is an alias of ``python -m friction_env.estimate``."""

import sys

from .estimation.cli import command

sys.exit(command())

"""``python -m friction_env.estimate LOG --vehicle NAME_OR_FILE --out OUT.csv|OUT.parquet``: the
offline estimator's command (also ``python -m friction_env``).

The command is :mod:`friction_env.estimation.cli`; reading and checking a log is
:mod:`friction_env.estimation.logs`. This module keeps the command's name and its public names.
"""

from __future__ import annotations

import sys

from .estimation.cli import CHUNK, command, main, process_log, results_index
from .estimation.logs import (
    OPTIONAL,
    REQUIRED,
    LogData,
    LogError,
    check_input_path,
    check_output_path,
    read_log,
    validate_log,
)

__all__ = ["CHUNK", "OPTIONAL", "REQUIRED", "LogData", "LogError", "check_input_path", "check_output_path", "command",
           "main", "process_log", "read_log", "results_index", "validate_log"]

if __name__ == "__main__":
    sys.exit(command())

"""Driving agents: rule-based decision logic, ABS/PID slip control, learned policies."""

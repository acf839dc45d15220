"""The vehicle and its world: the report's physics, compiled with numba.

* :mod:`.params` — vehicle parameters (``VehicleParams``, the registered Tauruses, vehicle files)
* :mod:`.tires` — the analytic tyre model and its peak slip
* :mod:`.surfaces` — the library of measured road-surface curves
* :mod:`.road` — roads: friction as a function of time, distance or lane
* :mod:`.profiles` — steer and brake input profiles
* :mod:`.dynamics` — the 8-DOF equations of motion (compiled)
* :mod:`.maneuver` — ``simulate``: a manoeuvre on a road, as a table
* :mod:`.sensors`, :mod:`.sensor_core` — the report's sensors (Table 4) and their compiled noise
"""

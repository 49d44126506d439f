"""
The flight physics, free of ROS: frames, atmosphere, tables, wind, integrator, dynamics.

``state`` (the named types passed between layers), ``frames`` (ECI/ECEF/NED/body rotations,
WGS84 geodesy), ``atmosphere`` (US Standard Atmosphere 1976), ``tables`` (1-D lookup),
``wind``, ``integrator`` (Dormand-Prince 4(5) with events), ``dynamics`` (forces, moments,
equations of motion), ``flight`` (the stepping API), ``iip`` (instantaneous impact point).
"""

"""Benchmarks that are not a ``mpc-casadi bench`` kind: measurements for developers of
the anchor-point generator and the ROS node, run from the repository root as
``python -m benchmarks.NAME`` (each module's docstring gives its command).

- ``anchor_generator``: the Python generator's time per step, 10 pedestrians;
- ``anchor_c``: the compiled generator against the Python one, agreement and time per call;
- ``anchor_closed_loop``: both generators' cost per step in a campaign's closed loop
  (the ``crowds`` extra: ORCA pedestrians);
- ``ros_latency``: scan to cmd_vel through the ROS 2 nodes (the ``ros`` extra).

They sit above the package in the layer contract (``pyproject.toml``): they import
``mpc_casadi``, never the other way round. Smoke tests: ``tests/test_benchmarks.py``.
"""

"""Perception in simulation: what a real wheelchair knows, not ground truth (thesis 3.1, 3.7).

Modules (NumPy and SciPy on :mod:`mpc_casadi.base`; import them directly):

* :mod:`.laser` - simulated 360-degree 2D laser (ray casting, noise, dropouts);
* :mod:`.segmentation` - breakpoint segmentation, polylines, convexification (3.1);
* :mod:`.lines` - maximally-violated line constraints from perceived chains (3.7.2);
* :mod:`.tracking` - moving-object tracker with EWMA estimates (``find_moving_objects``);
* :mod:`.social` - personal space, Algorithm 1 and socially-compliant constraints (3.7.1);
* :mod:`.pipeline` - one pass of all of the above, as the simulator uses it.
"""

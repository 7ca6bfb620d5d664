"""Pedestrian models behind one interface (``model.py``), chosen per scenario
(``pedestrians.model``, ``obstacles[].model``; docs/pedestrians.md):

    constant_velocity.py   each walks its velocity (the thesis's), in closed form
    orca.py                reciprocal velocity obstacles through RVO2 (the crowds extra)
    social_force.py        the extended social force model through pysocialforce (ditto)
    crowd.py               a scenario's pedestrians: one model per subset, one state array
"""

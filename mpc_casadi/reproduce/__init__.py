"""The thesis's Chapter 5, reproduced: ``mpc-casadi reproduce --out DIR`` runs every
experiment, draws each figure under the thesis's number and writes ``REPRODUCTION.md``,
the thesis's claims beside our measurements (docs/reproduction.md).

* ``runs.py``: a shipped scenario with a few settings changed, simulated once;
* ``wall.py``: 5.3-5.4, the wall and the four solver and constraint configurations;
* ``crossings.py``: 5.5 and 5.7; ``fast_crossing.py``: 5.6, and why its position
  constraints collide in the thesis and not here; ``events.py``: moments of a run;
* ``figures.py``, ``table.py``: the figures and the table; ``command.py``: the command.
"""

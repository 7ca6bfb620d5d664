"""The MPC problem in each solver's layout, and the one registry of solvers.

* :mod:`.registry` - every plugin: what it solves, its layouts and options, its C;
* :mod:`.opti` - the ``casadi.Opti`` form, the readable reference;
* :mod:`.positions`, :mod:`.condensed`, :mod:`.stagewise` - the same QP at low level;
* :mod:`.factory` - :func:`~.factory.make_problem` and the in-process backends.
"""

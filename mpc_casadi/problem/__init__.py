"""The MPC problem as data: what is baked into a solver, what changes at run time.

* :mod:`.structure` - :class:`~.structure.MpcStructure` (baked), :class:`~.structure.MpcSettings`
  and :class:`~.structure.StepData` (runtime), :class:`~.structure.StepResult` (an answer);
* :mod:`.parameters` - the one flat parameter vector and its symbolic views;
* :mod:`.velocity` - the velocity-constraint families (thesis 3.5);
* :mod:`.terminal` - the terminal weight from the Riccati equation (Eq. 3.11-3.13).

No scenario file and no solver here: the layers above build these from their own inputs.
"""

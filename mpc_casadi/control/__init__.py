"""One control step: half-plane constraints from what is seen, the solver backend, and the
controller that validates the answer, falls back, and limits the command."""

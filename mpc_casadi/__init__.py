"""mpc_casadi: tracking MPC with obstacle avoidance for differential-drive wheelchairs.

The package is layered; each layer imports only from the ones below it (checked by
import-linter, ``pyproject.toml``)::

    cli | ros           the mpc-casadi command | the ROS 2 nodes (the optional 'ros' extra)
    reproduce           the thesis's Chapter 5, experiment by experiment, figure by figure
    bench               the benchmarks behind `mpc-casadi bench`
    campaign            generated episodes on Dask, their store and report
    report              summary.json, plots, the output folder
    sim                 scenario files -> adapters -> the closed loop (plant, sensing)
    control             constraints from what is seen, backend choice, the controller step
    codegen             generate -> build -> load (cached by a hash of the formulation)
    solvers             one registry; the Opti form and the low-level layouts
    anchor | perception the anchor-point generator; laser, tracking, social constraints;
      | planning        a reference by progress, replanning round standing people
    problem             MpcStructure (baked) / MpcSettings, StepData (runtime), p
    base                errors, cache folders, plane geometry, the wheelchair model

One control step, as the simulator drives it::

    scenario --adapters--> Controller(structure, settings, backend)
    pose, obstacles, walls --> control.constraints --> StepData --> backend.solve
        --> StepResult --> validate / fall back / brake --> limit --> wheel speeds
"""

from .base.paths import quiet_matplotlib

__version__ = "0.1.0"

quiet_matplotlib()  # before any module imports matplotlib

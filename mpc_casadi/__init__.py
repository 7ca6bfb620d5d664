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

One control step, as the simulator drives it in Python (``controller.step: python``, the
readable reference; the default with ``backend: opti``)::

    scenario --adapters--> Controller(structure, settings, backend)
    pose, obstacles, walls --> control.constraints --> StepData --> backend.solve
        --> StepResult --> validate / fall back / brake --> limit --> wheel speeds

The same step compiled (``controller.step: c``, the default, docs/codegen.md)::

    MpcStructure --codegen.generate--> a C folder: the QP (CasADi's C, DAQP) and the
        whole step (codegen/controller.py, templates/mpc_controller.c)
    --codegen.build--> libmpc_step.so (cached by a hash of the formulation's source)
    --codegen.load--> CompiledMpc --> control.c_step.CController: the Controller's
        interface, one C call per step (constraints, solve, validate, recover, limit)
        --> wheel speeds
    anchor points: codegen.anchor builds templates/anchor_points.c into its own library,
        called in place of anchor.modify_trajectory (``avoidance.anchor_generator:
        compiled``, the default; docs/anchor_points.md)
"""

from .base.paths import quiet_matplotlib

__version__ = "0.1.0"

quiet_matplotlib()  # before any module imports matplotlib

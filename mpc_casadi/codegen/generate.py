"""Write the generated solver folder: C source and header, vendored solver, driver, README.

The folder is self-contained: the solver's headers and library are copied from the
installed casadi wheel into ``vendor/``, so the folder builds on another machine of the
same architecture with the one ``cc`` line of its README/Makefile, without casadi.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import casadi as ca

from ..problem.parameters import parameter_layout, parameter_size
from ..problem.structure import MpcStructure
from ..solvers import registry
from ..solvers.factory import make_problem
from . import controller, hot
from .driver import driver_source
from .templates import render

#: Name of the generated Function, file stem and C symbol prefix.
FUNCTION = "mpc_step"
LIBRARY = "libmpc_step.so"
DRIVER = "mpc_driver"
#: What the folder was generated for, read back and checked before the library is loaded.
META = "mpc_step.json"
#: The flags of every compile line: no contraction into fused multiply-adds (GCC's default
#: on aarch64), so the C rounds as the Python does, operation by operation.
CFLAGS = ("-O2", "-ffp-contract=off")


@dataclass(frozen=True)
class Generated:
    """A generated solver folder and how to compile it."""

    folder: Path
    structure: MpcStructure
    """The structure, its layout resolved (never ``auto``)."""
    n_p: int
    """Length of the parameter vector."""

    @property
    def sources(self) -> tuple[str, ...]:
        """C files of the step, compiled together (names inside the folder)."""
        if self.layout != "positions":
            return (f"{FUNCTION}.c",)
        return (*hot.SOURCES, controller.SOURCE) if self.has_step else hot.SOURCES

    @property
    def layout(self) -> str:
        return self.structure.layout

    @property
    def library(self) -> Path:
        return self.folder / LIBRARY

    def link_args(self) -> list[str]:
        lk = registry.info(self.structure.solver).linkage
        args = [f"vendor/lib/{name}" for name in lk.libraries]
        if lk.shared:
            args.append("-Wl,-rpath,$ORIGIN/vendor/lib")
        return args + ["-lm"]

    def library_command(self, cc: str = "cc") -> list[str]:
        """The one compiler call building the shared library (run inside the folder)."""
        return [cc, *CFLAGS, "-fPIC", "-shared", *self.sources, "-Ivendor/include", "-o",
                LIBRARY, *self.link_args()]

    def driver_command(self, cc: str = "cc") -> list[str]:
        """The one compiler call building the standalone real-time driver."""
        return [cc, *CFLAGS, f"{DRIVER}.c", *self.sources, "-Ivendor/include", "-o", DRIVER,
                *self.link_args()]

    @property
    def has_step(self) -> bool:
        """The whole controller step is in the library (``mpc_controller.h``)."""
        return self.layout == "positions" and controller.unsupported(self.structure) is None

    def step_driver_command(self, cc: str = "cc") -> list[str]:
        """The compiler call building the replay driver of the whole step."""
        return [cc, *CFLAGS, f"{controller.STEP_DRIVER}.c", *self.sources, "-Ivendor/include",
                "-o", controller.STEP_DRIVER, *self.link_args()]


def _shell(cmd: list[str]) -> str:
    return " ".join(f"'{a}'" if "$" in a else a for a in cmd)


def _patch_hpipm(source: Path) -> None:
    """Work around casadi 3.8.2's HPIPM code generation.

    The generated setup assigns the IPM options field by field and misses some
    (dual_gap_max, t0_init, ...), which then hold stack garbage: the IPM never meets its
    exit test and runs to its iteration limit. Setting the library defaults first, then
    the generated fields, gives the same options as the in-process plugin.
    """
    text = source.read_text()
    marker = "  p.hpipm_options.mu0"
    if marker not in text:
        raise RuntimeError("unexpected HPIPM code from casadi: cannot apply the options fix")
    line = "  d_ocp_qp_ipm_arg_set_default(ROBUST, &p.hpipm_options); /* mpc_casadi fix */\n"
    source.write_text(text.replace(marker, line + marker, 1))


def _vendor(folder: Path, solver: str) -> None:
    root = Path(ca.__file__).parent
    lk = registry.info(solver).linkage
    inc, lib = folder / "vendor" / "include", folder / "vendor" / "lib"
    inc.mkdir(parents=True, exist_ok=True)
    lib.mkdir(parents=True, exist_ok=True)
    for pattern in lk.headers:
        for path in (root / "include").glob(pattern):
            target = inc / path.name
            if path.is_dir():
                shutil.copytree(path, target, dirs_exist_ok=True)
            else:
                shutil.copy2(path, target)
    for name in lk.libraries:
        shutil.copy2(root / name, lib / name)


def generate(structure: MpcStructure, folder: Path, layout: str | None = None,
             key: str = "") -> Generated:
    """Generate the MPC step of ``structure`` into ``folder`` (created; files overwritten).

    ``layout`` overrides the structure's; ``key`` (the cache key) is recorded in
    ``mpc_step.json``. Raises :class:`~mpc_casadi.solvers.registry.UnsupportedSolverError`
    with one line when the structure does not generate to self-contained C."""
    if layout is not None:
        structure = replace(structure, layout=layout)
    reason = registry.codegen_unsupported(structure)
    if reason:
        raise registry.UnsupportedSolverError(f"cannot be generated to C: {reason}")
    structure = replace(structure, layout=registry.resolve_layout(structure, compiled=True))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if structure.layout == "positions":
        hot.write_sources(structure, folder)
        if controller.unsupported(structure) is None:
            controller.write_sources(structure, folder)
    else:
        cg = ca.CodeGenerator(f"{FUNCTION}.c", {"with_header": True})
        cg.add(make_problem(structure).to_function(FUNCTION))
        cg.generate(str(folder) + "/")
    if structure.solver == "hpipm":
        _patch_hpipm(folder / f"{FUNCTION}.c")
    _vendor(folder, structure.solver)
    gen = Generated(folder, structure, parameter_size(structure))
    (folder / f"{DRIVER}.c").write_text(driver_source(structure, gen.n_p))
    _write_docs(gen)
    (folder / META).write_text(json.dumps(metadata(structure, key), indent=1) + "\n")
    return gen


def metadata(structure: MpcStructure, key: str = "") -> dict:
    """What ``mpc_step.json`` records: the structure (layout resolved), the parameter
    vector's length, casadi's version and the cache key."""
    return {"structure": asdict(structure), "n_p": parameter_size(structure),
            "casadi": ca.__version__, "key": key}


def _write_docs(gen: Generated) -> None:
    s = gen.structure
    lib, drv = _shell(gen.library_command()), _shell(gen.driver_command())
    blanks = dict(N=s.horizon, M=s.n_slots, SOLVER=s.solver, LAYOUT=s.layout, LIBRARY=LIBRARY,
                  DRIVER=DRIVER, FUNCTION=FUNCTION, SOURCES=" ".join(gen.sources))
    (gen.folder / "Makefile").write_text(render(
        "Makefile.in", **blanks, LIBRARY_COMMAND=lib.replace("cc ", "$(CC) ", 1),
        DRIVER_COMMAND=drv.replace("cc ", "$(CC) ", 1).replace("$ORIGIN", "$$ORIGIN")))
    table = "\n".join(f"| `{k}` | {off} | {list(shape) or 'scalar'} |"
                      for k, (off, shape) in parameter_layout(s).items())
    (gen.folder / "README.md").write_text(render(
        "README.md.in", **blanks, CONTROLLER=controller.readme(gen.structure, gen.sources,
                                                          " ".join(gen.link_args())),
        VELOCITY=s.velocity_constraints,
        ACCELERATION=s.acceleration_constraints, NP=gen.n_p, LIBRARY_SHELL=lib,
        DRIVER_SHELL=drv, PARAMETER_TABLE=table))

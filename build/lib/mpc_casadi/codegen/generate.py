"""Write the generated solver folder: C source and header, vendored solver, driver, README.

The folder is self-contained: the solver's headers and library are copied from the
installed casadi wheel into ``vendor/``, so the folder builds on another machine of the
same architecture with the one ``cc`` line of its README/Makefile, without casadi.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca

from ..mpc import MpcStructure, parameter_layout, parameter_size
from ..stagewise import DEFAULT_LAYOUT, STAGEWISE_SOLVERS, make_problem, stage_dims
from . import hot
from .driver import driver_source

#: Name of the generated Function, file stem and C symbol prefix.
FUNCTION = "mpc_step"
LIBRARY = "libmpc_step.so"
DRIVER = "mpc_driver"
#: Bumped whenever the generated folder's content changes for the same structure.
FORMAT_VERSION = 6


@dataclass(frozen=True)
class Linkage:
    """What a solver plugin's generated code needs from the casadi wheel."""

    headers: tuple[str, ...]
    """Glob patterns under casadi/include, copied to vendor/include."""
    libraries: tuple[str, ...]
    """Files in the casadi package folder, copied to vendor/lib."""
    shared: bool
    """Shared libraries: the binaries find them through an rpath of $ORIGIN/vendor/lib."""


LINKAGE: dict[str, Linkage] = {
    "daqp": Linkage(("daqp",), ("libdaqpstat.a",), False),
    "osqp": Linkage(("osqp",), ("libosqpstatic.a",), False),
    "hpipm": Linkage(("hpipm_*.h", "blasfeo*.h"), ("libhpipm.so", "libblasfeo.so.0"), True),
    "qrqp": Linkage((), (), False),
}


@dataclass(frozen=True)
class Generated:
    """A generated solver folder and how to compile it."""

    folder: Path
    structure: MpcStructure
    layout: str
    n_p: int
    """Length of the parameter vector."""

    @property
    def sources(self) -> tuple[str, ...]:
        """C files of the step, compiled together (names inside the folder)."""
        return hot.SOURCES if self.layout == "positions" else (f"{FUNCTION}.c",)

    @property
    def library(self) -> Path:
        return self.folder / LIBRARY

    def link_args(self) -> list[str]:
        lk = LINKAGE[self.structure.solver]
        args = [f"vendor/lib/{name}" for name in lk.libraries]
        if lk.shared:
            args.append("-Wl,-rpath,$ORIGIN/vendor/lib")
        return args + ["-lm"]

    def library_command(self, cc: str = "cc") -> list[str]:
        """The one compiler call building the shared library (run inside the folder)."""
        return [cc, "-O2", "-fPIC", "-shared", *self.sources, "-Ivendor/include", "-o",
                LIBRARY, *self.link_args()]

    def driver_command(self, cc: str = "cc") -> list[str]:
        """The one compiler call building the standalone real-time driver."""
        return [cc, "-O2", f"{DRIVER}.c", *self.sources, "-Ivendor/include", "-o", DRIVER,
                *self.link_args()]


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
    lk = LINKAGE[solver]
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


def generate(structure: MpcStructure, folder: Path, layout: str | None = None) -> Generated:
    """Generate the MPC step of ``structure`` into ``folder`` (created; files overwritten)."""
    if structure.solver not in STAGEWISE_SOLVERS:
        raise ValueError(
            f"solver {structure.solver!r} cannot be generated to self-contained C; "
            f"use one of {', '.join(STAGEWISE_SOLVERS)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    layout = layout or DEFAULT_LAYOUT[structure.solver]
    if layout == "positions":
        problem = hot.write_sources(structure, folder)
    else:
        problem = make_problem(structure, layout=layout)
        cg = ca.CodeGenerator(f"{FUNCTION}.c", {"with_header": True})
        cg.add(problem.to_function(FUNCTION))
        cg.generate(str(folder) + "/")
    if structure.solver == "hpipm":
        _patch_hpipm(folder / f"{FUNCTION}.c")
    _vendor(folder, structure.solver)
    gen = Generated(folder, structure, problem.layout, parameter_size(structure))
    (folder / f"{DRIVER}.c").write_text(driver_source(structure, gen.n_p))
    _write_docs(gen)
    meta = {"structure": asdict(structure), "layout": problem.layout, "n_p": gen.n_p,
            "casadi": ca.__version__, "format": FORMAT_VERSION,
            "parameter_layout": {k: [off, list(shape)] for k, (off, shape)
                                 in parameter_layout(structure).items()},
            "stage_dims": asdict(stage_dims(structure))}
    (folder / "mpc_step.json").write_text(json.dumps(meta, indent=1) + "\n")
    return gen


def _write_docs(gen: Generated) -> None:
    s = gen.structure
    lib, drv = _shell(gen.library_command()), _shell(gen.driver_command())
    (gen.folder / "Makefile").write_text(
        f"# Generated by mpc_casadi: the MPC step (N={s.horizon}, {s.n_slots} half-plane "
        f"slots, {s.solver}, {gen.layout} layout).\nCC ?= cc\n\n"
        f"all: {LIBRARY} {DRIVER}\n\n"
        f"{LIBRARY}: {' '.join(gen.sources)} {FUNCTION}.h\n\t"
        f"{lib.replace('cc ', '$(CC) ', 1)}\n\n"
        f"{DRIVER}: {DRIVER}.c {' '.join(gen.sources)} {FUNCTION}.h\n\t"
        f"{drv.replace('cc ', '$(CC) ', 1).replace('$ORIGIN', '$$ORIGIN')}\n\n"
        f"clean:\n\trm -f {LIBRARY} {DRIVER}\n")
    layout = "\n".join(f"| `{k}` | {off} | {list(shape) or 'scalar'} |"
                       for k, (off, shape) in parameter_layout(s).items())
    (gen.folder / "README.md").write_text(f"""# Generated MPC step (mpc_casadi)

Structure baked in: horizon N = {s.horizon}, velocity constraints `{s.velocity_constraints}`,
acceleration constraints {s.acceleration_constraints}, {s.n_slots} half-plane slots,
solver `{s.solver}` ({gen.layout} layout). Everything else (weights, tau, limits, state,
reference, headings, last input, half-planes) is the runtime parameter vector `p`
({gen.n_p} doubles, layout below).

Self-contained: the solver's headers and library are in `vendor/` (copied from the casadi
wheel). Build on any machine of the same architecture with a C compiler:

    {lib}
    {drv}

(or `make`). `{FUNCTION}.h` declares `int {FUNCTION}(const casadi_real** arg,
casadi_real** res, casadi_int* iw, casadi_real* w, int mem)` with `arg[0] = p` and
`res = {{U (2xN, column-major), X (2x(N+1)), S ({s.n_slots})}}`; it returns nonzero when the
solver fails. Size the work arrays with `{FUNCTION}_work`.

## The real-time driver

    ./{DRIVER} [--inputs FILE] [--steps K] [--rate HZ] [--times FILE] [--outputs FILE]

runs the step at a fixed rate (default 1000 Hz; 0 = back to back) over the parameter
vectors in FILE (binary: int64 count, int64 length, then count x length doubles, as
written by `mpc_casadi.codegen.driver.write_inputs`), or without `--inputs` over a
synthetic closed loop (straight reference, 3 walls), and prints per-step solve times
(`--times`), the first input u(k) and the return flag of each step (`--outputs`), and a
summary line: steps,
median, p99 and max solve time, deadline misses
(solve time beyond the period), solver failures.

## Parameter vector

| block | offset | shape (row-major) |
|---|---|---|
{layout}
""")

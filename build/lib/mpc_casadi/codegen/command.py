"""``mpc-casadi codegen CONFIG.yaml --out DIR``: the solver folder of a scenario's controller."""

from __future__ import annotations

from pathlib import Path

import yaml

from ..backends import compiled_unsupported
from ..config import ScenarioError, load_scenario, scenario_from_dict
from ..errors import UserError
from ..mpc import MpcStructure
from .build import build
from .generate import DRIVER, FUNCTION, generate

#: Filled in when the file has only a ``controller`` (and ``robot``) mapping.
_STUB = {"name": "codegen", "reference": {"waypoints": [[0.0, 0.0]]}}


def structure_from_file(path: Path) -> MpcStructure:
    """The MPC structure of a scenario file, or of a file holding only its controller."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read file ({err.strerror})") from None
    except yaml.YAMLError:
        data = None  # load_scenario below reports where the YAML is malformed
    if isinstance(data, dict) and "reference" not in data and "name" not in data:
        scenario = scenario_from_dict(_STUB | data, str(path))
    else:
        scenario = load_scenario(path)
    return MpcStructure.from_config(scenario.controller)


def codegen(config: Path, out: Path) -> list[str]:
    """Generate, compile and describe; returns the lines to print."""
    structure = structure_from_file(config)
    reason = compiled_unsupported(structure)
    if reason:
        raise UserError(f"{config}: controller: {reason}")
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"--out {out}: cannot create the folder ({err.strerror})") from None
    gen = generate(structure, Path(out))
    build(gen, driver=True)
    s = structure
    return [
        f"generated the MPC step (N={s.horizon}, {s.n_slots} half-plane slots, {s.solver}, "
        f"{gen.layout} layout) in {gen.folder}",
        f"  C sources and header: {', '.join(gen.sources)}, {FUNCTION}.h",
        f"  shared library:       {gen.library}",
        f"  real-time driver:     {gen.folder / DRIVER} (try: --steps 1000 --rate 1000)",
        f"  rebuild anywhere:     see {gen.folder / 'README.md'} or run make",
    ]

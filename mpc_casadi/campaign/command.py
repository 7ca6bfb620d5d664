"""``mpc-casadi campaign``: run a campaign, report on one, or write one episode's scenario.

    mpc-casadi campaign CAMPAIGN.yaml --out DIR [--workers K] [--scheduler ADDRESS]
                        [--cache-dir DIR] [--variant V]
    mpc-casadi campaign report DIR [--cache-dir DIR]
    mpc-casadi campaign scene CAMPAIGN.yaml --seed S [--variant V] --out FILE.yaml
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import yaml

from ..base.errors import Interrupted, UserError, short_path
from ..control.backends import OncePerCause
from ..report.output import MANIFEST, prepare_dir, write_text
from .folder import CAMPAIGN_FILE, check_folder, claim
from .report import write_report
from .spec import load_campaign
from .store import RESULTS

SCENE = "campaign scene CAMPAIGN.yaml --seed S [--variant V] --out FILE.yaml"


def add_arguments(parser) -> None:
    parser.add_argument("target", help="CAMPAIGN.yaml, or 'report' or 'scene'")
    parser.add_argument("rest", nargs="?", help="report: the campaign folder; scene: the "
                                               "campaign file")
    parser.add_argument("--out", help="campaign folder (run: new, or this campaign's to "
                                      "resume), scenario file (scene)")
    parser.add_argument("--workers", type=int, default=2,
                        help="Dask workers on this machine (default 2)")
    parser.add_argument("--scheduler", help="address of an existing Dask scheduler")
    parser.add_argument("--cache-dir", help="folder of generated solvers (default: "
                                            "$MPC_CASADI_CODEGEN_CACHE or the cache folder; "
                                            "report: the one the campaign ran with)")
    parser.add_argument("--seed", type=int, help="scene: the episode's seed")
    parser.add_argument("--variant", help="scene: the variant (default: the first); run: "
                                           "only this variant (default: all)")
    parser.add_argument("--replay", type=int, default=10,
                        help="worst episodes replayed in the report (default 10)")


def command(args, path_of) -> int:
    """``path_of(text, what)`` turns an option into a path, refusing an empty one."""
    if args.replay < 0:
        raise UserError(f"campaign: --replay {args.replay}: expected the number of worst "
                        "episodes to replay, 0 or more")
    cache_dir = path_of(args.cache_dir, "--cache-dir")
    if args.target == "report":
        return _report(args, path_of, cache_dir)
    if args.target == "scene":
        return _scene(args, path_of)
    source = path_of(args.target, "campaign file", "a YAML file")
    spec = load_campaign(source)
    if args.variant is not None:  # one variant alone: its own campaign, folder and report
        spec = replace(spec, variants={args.variant: _variant(spec, args.variant, "campaign")})
    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: expected at least 1")
    folder = path_of(args.out, "--out")
    if folder is None:
        raise UserError("campaign: --out: expected the campaign folder")
    try:  # Dask: the optional 'crowds' extra
        from .runner import check_address, run_campaign
    except ImportError as err:
        raise UserError(f"campaign: needs Dask ({err.name} is not installed); install "
                        "the 'crowds' extra: pip install -e '.[crowds]'") from None
    if args.scheduler is not None:
        check_address(args.scheduler)
    target = check_folder(folder)
    existed = target.exists()
    if existed:  # a folder to resume takes writes, checked before its store is read
        prepare_dir(target)
    warn = OncePerCause()  # what falls back, said once for the campaign and its report

    def prepare(path: Path) -> Path:  # once connected: a bad scheduler leaves nothing
        out = prepare_dir(path)
        claim(out, spec)  # before any episode runs: whose folder, its rows, writable
        return out

    try:
        run_campaign(spec, target, args.workers, args.scheduler, cache_dir, warn=warn,
                     source=short_path(str(source)), prepare=prepare)
    except BaseException:
        _as_found(target, existed)
        raise
    try:
        report = write_report(target, source=str(Path(source)), replay=args.replay,
                              cache_dir=cache_dir, warn=warn)
    except KeyboardInterrupt:
        raise Interrupted(f"campaign {spec.name}: interrupted by Ctrl-C while writing the "
                          f"report; every episode is stored in {short_path(target, 80)}; "
                          "mpc-casadi campaign report DIR writes it") from None
    print(f"wrote {report}")
    return 0


def _variant(spec, name: str, what: str) -> dict:
    """The settings of variant ``name``, or one line naming the ones there are."""
    if name not in spec.variants:
        raise UserError(f"{what}: --variant {name!r}: expected one of "
                        f"{', '.join(spec.variants)}")
    return spec.variants[name]


def _as_found(out: Path, existed: bool) -> None:
    """A campaign that stopped before writing anything leaves no record of itself, and no
    folder it created."""
    try:
        if [p.name for p in out.iterdir()] == [MANIFEST]:
            (out / MANIFEST).unlink()
        if not existed and not any(out.iterdir()):
            out.rmdir()
    except OSError:
        pass  # what is left is a campaign's, and it is refused or resumed as one


def _report(args, path_of, cache_dir: Path | None) -> int:
    folder = path_of(args.rest, "report: the campaign folder")
    if folder is None:
        raise UserError("campaign report: expected the campaign folder: campaign report DIR")
    for name in (CAMPAIGN_FILE, RESULTS):
        if not (folder / name).is_file():
            raise UserError(f"campaign report {short_path(folder)}: no {name} there; "
                            "expected a campaign folder")
    out = prepare_dir(check_folder(folder, "campaign report",
                                   "a folder holding only what a campaign wrote"),
                      "campaign report")
    print(f"wrote {write_report(out, replay=args.replay, cache_dir=cache_dir)}")
    return 0


def _scene(args, path_of) -> int:
    source = path_of(args.rest, "scene: the campaign file", "a YAML file")
    if source is None:
        raise UserError(f"campaign scene: expected the campaign file: {SCENE}")
    spec = load_campaign(source)
    if args.seed is None:
        raise UserError("campaign scene: --seed: expected the episode's seed")
    if args.seed < 0:
        raise UserError(f"campaign scene: --seed {args.seed}: expected a seed of 0 or more")
    variant = args.variant or next(iter(spec.variants))
    _variant(spec, variant, "campaign scene")
    out = path_of(args.out, "--out", "a file")
    if out is None:
        raise UserError("campaign scene: --out: expected the scenario file to write")
    where = f"campaign scene: --out {short_path(out)}"
    if out.is_dir():
        raise UserError(f"{where}: is a folder; expected the scenario file to write")
    parent = Path(os.path.abspath(out)).parent
    if not parent.is_dir():
        raise UserError(f"{where}: no folder {short_path(parent)}; expected a file in an "
                        "existing folder")
    spec.episode(args.seed, variant)  # validated before it is written
    try:
        write_text(out, yaml.safe_dump(spec.scenario_doc(args.seed, variant), sort_keys=False))
    except OSError as err:
        raise UserError(f"{where}: cannot write it ({err.strerror})") from None
    print(f"wrote {out}")
    return 0

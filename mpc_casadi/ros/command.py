"""The ``mpc-casadi-ros`` command (docs/ros2.md).

::

    mpc-casadi-ros controller [--no-autostart] [--ros-args --params-file PARAMS.yaml ...]
    mpc-casadi-ros sim SCENARIO.yaml [--out DIR] [--clock lockstep|real_time|wall]
                       [--real-time-factor F] [--answer-timeout S] [--stamped] [--ros-args ...]
    mpc-casadi-ros params SCENARIO.yaml [--out FILE]

Exit status as ``mpc-casadi``'s: 0 on success, 2 on bad input (one line: the params file
or scenario, the key and what was expected; the controller node does not activate) and
when the ``ros`` extra is not installed, 1 on an internal error, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import yaml

from ..base.errors import LINE, UserError, one_line, short_path
from ..report.output import check_target
from ..sim.config import load_scenario
from .params import params_of_scenario, read_params_file, sections_for

PREFIX = "mpc-casadi-ros: "
NO_EXTRA = ("the ROS 2 nodes need the 'ros' extra (pip install -e '.[ros]'), which is not "
            "installed here ({})")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, one_line(f"{PREFIX}{message} (see {self.prog} --help)") + "\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mpc-casadi-ros", description="the MPC controller and the simulator "
                                                   "as ROS 2 nodes")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    ctrl = sub.add_parser("controller", help="the lifecycle controller node; ROS arguments "
                                             "follow --ros-args")
    ctrl.add_argument("--no-autostart", action="store_true",
                      help="wait for lifecycle transitions instead of configuring and "
                           "activating at once")
    sim = sub.add_parser("sim", help="a scenario's world as a node (odom, scan, clock, plan)")
    sim.add_argument("scenario", help="scenario YAML file")
    sim.add_argument("--out", help="folder for summary.json and log.npz when the run ends")
    sim.add_argument("--clock", choices=("lockstep", "real_time", "wall"), default="lockstep",
                     help="lockstep: a period per command (default); real_time: paced by "
                          "the wall clock; wall: system-time stamps, no /clock")
    sim.add_argument("--real-time-factor", type=float, default=1.0,
                     help="speed of --clock real_time (default 1)")
    sim.add_argument("--answer-timeout", type=float, default=2.0,
                     help="lockstep: wall seconds to wait for a command before the last "
                          "one is held (default 2)")
    sim.add_argument("--stamped", action="store_true", help="cmd_vel is TwistStamped")
    params = sub.add_parser("params", help="the controller's params file for a scenario")
    params.add_argument("scenario", help="scenario YAML file")
    params.add_argument("--out", help="file to write (default: standard output)")
    return p


def _split(argv: list[str]) -> tuple[list[str], list[str]]:
    """(our arguments, the ROS arguments from ``--ros-args`` on)."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def params_files(ros_args: list[str]) -> list[str]:
    """The params files named in the ROS arguments."""
    return [ros_args[i + 1] for i, a in enumerate(ros_args[:-1]) if a == "--params-file"]


def cli_params(ros_args: list[str]) -> frozenset[str]:
    """The parameter names set on the command line (``-p name:=value``, ``--param``,
    also ``-p node:name:=value``)."""
    out = set()
    for flag, value in zip(ros_args[:-1], ros_args[1:], strict=True):
        if flag in ("-p", "--param") and ":=" in value:
            name = value.split(":=", 1)[0]
            out.add(name.rsplit(":", 1)[-1])
    return frozenset(out)


def params_source(ros_args: list[str]) -> str:
    """The params file named in the ROS arguments (the last one), for error lines."""
    files = params_files(ros_args)
    return short_path(files[-1]) if files else "parameters"


def _params(args) -> int:
    scenario = load_scenario(args.scenario)
    text = yaml.safe_dump(params_of_scenario(scenario), sort_keys=False)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.out).write_text(text)
    except OSError as err:
        raise UserError(f"--out {short_path(args.out)}: cannot write ({err.strerror})"
                        ) from None
    return 0


def _ros(args, ros_args: list[str]) -> int:
    try:  # rclpy and the messages: the optional 'ros' extra, so imported only here
        import rclpy  # the 'ros' extra
        from rclpy.executors import SingleThreadedExecutor  # the 'ros' extra
        from rclpy.signals import SignalHandlerOptions  # the 'ros' extra

        # the nodes import the message packages: the 'ros' extra
        from . import controller_node, sim_node
    except ImportError as err:
        raise UserError(NO_EXTRA.format(one_line(str(err), 80))) from None
    scenario = out = None
    files = {f: read_params_file(f) for f in params_files(ros_args)}  # before rcl reads them
    if args.command == "sim":
        scenario = load_scenario(args.scenario)
        out = check_target(Path(args.out)) if args.out else None
    try:
        rclpy.init(args=["mpc-casadi-ros", *ros_args],
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # rcl's: a params file it cannot parse, a bad remapping
        raise UserError(f"{params_source(ros_args)}: ROS cannot read the arguments "
                        f"({one_line(str(err), 160)})") from None
    executor = SingleThreadedExecutor()
    try:
        if args.command == "controller":
            node = controller_node.ControllerNode(source=params_source(ros_args),
                                                 cli=cli_params(ros_args))
            if files and not sections_for(files, node.get_fully_qualified_name()):
                raise UserError(f"{', '.join(map(short_path, files))}: no ros__parameters for "
                                f"node {node.get_fully_qualified_name()!r} (nor '/**'); "
                                "expected its name as the top-level key")
            executor.add_node(node)
            if not args.no_autostart:
                if node.trigger_configure() != controller_node.TransitionCallbackReturn.SUCCESS:
                    return 2  # the node logged the one line saying why
                node.trigger_activate()
            try:
                while True:  # a timeout, so a signal's handler runs even with no traffic
                    executor.spin_once(timeout_sec=0.1)
            finally:
                if node.pilot is not None:
                    node.trigger_shutdown()  # a zero command, then release
            return 0
        node = sim_node.SimNode(scenario, clock=args.clock,
                                real_time_factor=args.real_time_factor,
                                answer_timeout=args.answer_timeout, stamped=args.stamped,
                                out=out)
        executor.add_node(node)
        while not node.finished:
            executor.spin_once(timeout_sec=0.1)
        if out is not None:
            print(f"wrote {out}")
        return 0
    finally:
        executor.shutdown()
        rclpy.try_shutdown()


#: Bounds of the sim's timing options: (option, attribute, largest).
TIMING = (("--real-time-factor", "real_time_factor", 1000.0),
          ("--answer-timeout", "answer_timeout", 86400.0))


def _check_timing(args) -> None:
    """The sim's timing options: each a finite number above 0, up to its bound."""
    for option, name, largest in TIMING:
        value = getattr(args, name)
        if not 0.0 < value <= largest:  # also nan
            raise UserError(f"sim: {option} {value:g}: expected a number above 0 and at "
                            f"most {largest:g}")


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    ours, ros_args = _split(sys.argv[1:] if argv is None else list(argv))
    args = _parser().parse_args(ours)
    signal.signal(signal.SIGTERM, _interrupt)  # a launcher's stop: as Ctrl-C
    try:
        if args.command == "sim":
            _check_timing(args)
        return _params(args) if args.command == "params" else _ros(args, ros_args)
    except UserError as err:
        print(one_line(PREFIX + str(err), LINE), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PREFIX}stopped by a signal", file=sys.stderr)
        return 130
    except Exception as err:  # one line, not a traceback
        print(one_line(f"{PREFIX}internal error: {type(err).__name__}: {err}", LINE),
              file=sys.stderr)
        return 1

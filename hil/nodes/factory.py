"""Node construction by role name (a registry), with the options every node shares.

``NODE_FACTORIES[role](options)`` builds the node logic for ``plant`` (the brake
corner), ``ecu`` (EcuTask with the fixed-point fuzzy controller) or ``vcu`` (the
scenario). :class:`NodeOptions` travels to child processes as flags
(:meth:`NodeOptions.to_argv` / :func:`options_from_args`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from firmware_model.errors import InputError
from hil.scenarios import get_scenario

PERIOD_S = 1e-3  # the ECU task period T (architecture.md)
DEFAULT_RT_PRIORITY = 50


@dataclass(frozen=True)
class NodeOptions:
    """What the nodes of one run share.

    ``duration_s`` None = the scenario's own duration; ``spin_s`` is how long before
    a realtime release the ECU busy-polls instead of sleeping (s).
    """

    scenario: str = "paper-fig7"
    duration_s_override: float | None = None
    params_path: Path | None = None
    tables_path: Path | None = None
    period_s: float = PERIOD_S
    spin_s: float = 3e-4
    max_wall_s: float = 3600.0
    rt_priority: int = 0  # SCHED_FIFO priority of the nodes and the server (0 = normal)

    def __post_init__(self) -> None:
        get_scenario(self.scenario)  # InputError for an unknown name
        if self.duration_s_override is not None and not (
            0 < self.duration_s_override <= 3600
        ):
            raise InputError(f"--duration {self.duration_s_override}: must be in (0, 3600] s")

    @property
    def duration_s(self) -> float:
        if self.duration_s_override is not None:
            return self.duration_s_override
        return get_scenario(self.scenario).duration_s

    @property
    def cycles(self) -> int:
        """Number of ECU cycles k = 0 .. cycles-1 of the run."""
        return max(1, round(self.duration_s / self.period_s))

    def to_argv(self) -> list[str]:
        argv = ["--scenario", self.scenario]
        if self.duration_s_override is not None:
            argv += ["--duration", repr(self.duration_s_override)]
        if self.params_path is not None:
            argv += ["--params", str(self.params_path)]
        if self.tables_path is not None:
            argv += ["--tables", str(self.tables_path)]
        argv += ["--spin", repr(self.spin_s), "--rt-priority", str(self.rt_priority)]
        return argv


def add_node_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper-fig7", help="scenario name (hil.scenarios)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="override the scenario's duration (s)")
    parser.add_argument("--params", type=Path, default=None, metavar="TOML",
                        help="plant parameter file (default plant/data/emb_default.toml)")
    parser.add_argument("--tables", type=Path, default=None, metavar="JSON",
                        help="fixed-point controller tables (default: shipped tables)")
    parser.add_argument("--spin", type=float, default=3e-4, metavar="S",
                        help="realtime ECU: busy-poll this long before each release (s)")
    parser.add_argument("--rt-priority", type=int, default=None, metavar="N",
                        help="SCHED_FIFO priority 1..99 for the nodes and the bus server, "
                        "0 = normal scheduler (default: 50 in `run --mode realtime`, else 0); "
                        "without CAP_SYS_NICE it is refused and the stats say so")


def options_from_args(args: argparse.Namespace) -> NodeOptions:
    return NodeOptions(
        scenario=args.scenario,
        duration_s_override=args.duration,
        params_path=args.params,
        tables_path=args.tables,
        spin_s=args.spin,
        rt_priority=(
            args.rt_priority
            if args.rt_priority is not None
            else (DEFAULT_RT_PRIORITY if getattr(args, "mode", "") == "realtime"
                  and getattr(args, "command", "") == "run" else 0)
        ),
    )


def make_plant(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.corner
    from hil.nodes.corner import CornerNode

    return CornerNode.create(options)


def make_ecu(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.ecu
    from hil.nodes.ecu import EcuNode

    return EcuNode.create(options)


def make_vcu(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.vcu
    from hil.nodes.vcu import VcuNode

    return VcuNode(get_scenario(options.scenario), options.cycles, options.period_s)


def make_echo(_options: NodeOptions):  # noqa: ANN201 - see hil.nodes.echo
    from hil.nodes.echo import EchoNode

    return EchoNode()


NODE_FACTORIES: dict[str, Callable[[NodeOptions], object]] = {
    "plant": make_plant,
    "ecu": make_ecu,
    "vcu": make_vcu,
    "echo": make_echo,  # bus round-trip baseline (benchmark)
}

"""Node construction by role name (a registry), with the options every node shares.

``NODE_FACTORIES[role](options)`` builds the node logic for ``plant`` (the brake
corner), ``ecu`` (EcuTask with the fixed-point fuzzy controller) or ``vcu`` (the
scenario). :class:`NodeOptions` travels to child processes as flags
(:meth:`NodeOptions.to_argv` / :func:`options_from_args`).

Fault injection (``--fault SPEC``, repeatable; grammar in :mod:`hil.faults.spec`,
docs/reliability.md): every node wraps its own bus in a
:class:`hil.faults.injector.FaultInjectingBus` with the whole plan (:func:`wrap_node_bus`), so a
``dir=tx`` fault acts on the frames a node sends (only the sender of a frame id ever
matches it), a ``dir=rx`` fault on the frames a node receives. Each role draws from its
own seeded stream (:data:`ROLE_SALT`). Lockstep is paced by frames and assumes lossless
delivery, so :func:`check_fault_mode` rejects loss-type faults there (see its docstring).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from firmware_model.com import TASK_PERIOD_MS
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_VOLTAGE_CMD,
    VCU_BRAKE_REQUEST,
    frame_id,
)
from firmware_model.controllers import (
    C_ECU_CONTROLLERS,
    DEFAULT_CONTROLLER,
    ECU_CONTROLLERS,
    check_controller,
)
from firmware_model.ecu_impl import DEFAULT_ECU_IMPL, ECU_IMPLS, check_ecu_impl
from firmware_model.errors import InputError
from hil.faults.spec import ROLE_SALT, FaultPlan, FaultSpec, parse_fault_spec
from hil.outputs import check_number, number
from hil.scenarios import get_scenario

PERIOD_S = TASK_PERIOD_MS * 1e-3  # the ECU task period T, s (firmware_model.com)
DEFAULT_RT_PRIORITY = 50
MAX_RT_PRIORITY = 99  # SCHED_FIFO priorities are 1..99 (0: the normal scheduler)
MAX_DURATION_S = 3600.0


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
    faults: tuple[str, ...] = ()  # --fault SPEC texts (hil.faults.spec); () = no faults
    ecu_impl: str = DEFAULT_ECU_IMPL  # the ECU node's implementation (firmware_model.ecu_impl)
    controller: str = DEFAULT_CONTROLLER  # the ECU node's controller (firmware_model.controllers)

    def __post_init__(self) -> None:
        get_scenario(self.scenario)  # InputError for an unknown name
        object.__setattr__(self, "faults", tuple(self.faults))
        if self.faults:
            parse_fault_spec(self.faults)  # InputError (one line) for a bad SPEC
        if self.duration_s_override is not None and not (
            0 < self.duration_s_override <= MAX_DURATION_S
        ):
            raise InputError(f"--duration {self.duration_s_override}: must be in "
                             f"(0, {MAX_DURATION_S:g}] s")
        check_number("--spin", self.spin_s, 0.0, self.period_s, unit="s")
        check_number("--rt-priority", self.rt_priority, 0, MAX_RT_PRIORITY)
        check_number("--max-wall", self.max_wall_s, 0.0, lo_open=True, unit="s")
        if self.ecu_impl not in ECU_IMPLS:
            check_ecu_impl(self.ecu_impl)  # InputError: unknown name
        check_controller(self.controller, self.ecu_impl)  # InputError: unknown, or not in C

    @property
    def duration_s(self) -> float:
        if self.duration_s_override is not None:
            return self.duration_s_override
        return get_scenario(self.scenario).duration_s

    @property
    def fault_plan(self) -> FaultPlan | None:
        """The parsed ``--fault`` plan, None without faults."""
        return parse_fault_spec(self.faults) if self.faults else None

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
        for spec in self.faults:
            argv.append(f"--fault={spec}")  # one token: a SPEC may contain spaces
        if self.ecu_impl != DEFAULT_ECU_IMPL:
            argv += ["--impl", self.ecu_impl]
        if self.controller != DEFAULT_CONTROLLER:
            argv += ["--controller", self.controller]
        return argv


def add_node_arguments(parser: argparse.ArgumentParser, ecu_flag: str = "--impl") -> None:
    """The options every node shares; ``ecu_flag`` names the ECU implementation's flag
    (``--impl`` on `emb-hil node`, ``--ecu`` on `emb-hil run`)."""
    parser.add_argument(ecu_flag, dest="ecu_impl", choices=tuple(ECU_IMPLS),
                        default=DEFAULT_ECU_IMPL,
                        help="ECU implementation: python (the integer model, the specification) "
                        "or c (the C99 firmware of firmware_model/c through its binding, "
                        "bit-exact with it); the ECU node only")
    parser.add_argument("--controller", choices=tuple(ECU_CONTROLLERS), default=DEFAULT_CONTROLLER,
                        help="the ECU's integer controller (firmware_model.controllers; default "
                        f"{DEFAULT_CONTROLLER}; fuzzy is the paper's table law; the C ECU runs "
                        f"{', '.join(sorted(C_ECU_CONTROLLERS))}); the ECU node only")
    parser.add_argument("--scenario", default="paper-fig7", help="scenario name (hil.scenarios)")
    parser.add_argument("--duration", **number(0.0, MAX_DURATION_S, lo_open=True, unit="s"),
                        default=None, metavar="S", help="override the scenario's duration (s)")
    parser.add_argument("--params", type=Path, default=None, metavar="TOML",
                        help="plant parameter file (default plant/data/emb_default.toml)")
    parser.add_argument("--tables", type=Path, default=None, metavar="JSON",
                        help="fixed-point controller tables (default: shipped tables)")
    parser.add_argument("--spin", **number(0.0, PERIOD_S, unit="s"), default=3e-4,
                        metavar="S",
                        help="realtime ECU: busy-poll this long before each release (s, at "
                        "most one period)")
    parser.add_argument("--rt-priority", **number(0, MAX_RT_PRIORITY, integer=True),
                        default=None, metavar="N",
                        help="SCHED_FIFO priority 1..99 for the nodes and the bus server, "
                        "0 = normal scheduler (default: 50 in `run --mode realtime`, else 0); "
                        "without CAP_SYS_NICE it is refused and the stats say so")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject bus faults (repeatable), e.g. "
                        "'seed=7; drop@CORNER_ClampForce:start=150,count=5'; kinds drop, delay, "
                        "flip, counter, babble, stuck; grammar: hil/faults/spec.py, "
                        "docs/reliability.md (`emb-hil faults loop --help`). Every node wraps its "
                        "bus with the plan; lockstep rejects frame loss (use --mode realtime)")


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
        faults=tuple(getattr(args, "fault", None) or ()),
        ecu_impl=_checked_impl(args),
        controller=getattr(args, "controller", DEFAULT_CONTROLLER),
    )


def _checked_impl(args: argparse.Namespace) -> str:
    """The ECU implementation asked for; InputError (naming the flag the user typed)
    when it cannot run here, e.g. ``c`` without the compiled module."""
    impl = getattr(args, "ecu_impl", DEFAULT_ECU_IMPL)
    check_ecu_impl(impl, "--ecu" if getattr(args, "command", "") == "run" else "--impl")
    return impl


#: frames a lockstep node waits for before its next step (docs/architecture.md, cycle
#: semantics): the ECU for ClampForce (+ MotorState, BrakeRequest every 10th cycle), the
#: corner for ECU_VoltageCmd, the VCU for MotorState. ECU_Status paces nobody.
LOCKSTEP_PACING_IDS = frozenset(
    frame_id(name) for name in (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST, ECU_VOLTAGE_CMD))


def _paces_lockstep(fault: FaultSpec) -> bool:
    return not fault.frame_ids or bool(fault.frame_ids & LOCKSTEP_PACING_IDS)


def check_fault_mode(options: NodeOptions, mode: str) -> None:
    """Reject fault plans that lockstep cannot run (InputError, one line).

    Lockstep has no clock: a node runs its next step when the frames it waits for have
    arrived (``LOCKSTEP_PACING_IDS``). A frame that is never delivered therefore stalls
    the loop instead of becoming a COM timeout, and an extra frame on a pacing
    identifier (babble) would start a cycle early. So ``drop`` on a pacing frame (or on
    all frames) and ``babble`` with a pacing ``id`` are refused in lockstep; run them
    with ``--mode realtime``, where the ECU task runs every 1 ms and its timeouts handle
    the loss, or in the simulated-time loop `emb-hil faults loop`. Faults that keep
    every frame (flip, counter, stuck, delay) and loss of ECU_Status are accepted in
    lockstep and stay bit-reproducible (same SPEC and seed, same frames).
    """
    plan = options.fault_plan
    if plan is None or mode != "lockstep":
        return
    for fault in plan.faults:
        if fault.kind == "drop" and _paces_lockstep(fault):
            raise InputError(
                f"--fault {fault.describe()!r} with --mode lockstep: lockstep is paced by "
                "frames, a dropped frame stalls the loop instead of timing out; use --mode "
                "realtime (or `emb-hil faults loop`)")
        if fault.kind == "babble" and int(fault.param("id")) in LOCKSTEP_PACING_IDS:  # type: ignore[call-overload]
            raise InputError(
                f"--fault {fault.describe()!r} with --mode lockstep: babble on a frame that "
                "paces the lockstep loop would start cycles early; use --mode realtime or "
                "another id=")


def wrap_node_bus(bus, options: NodeOptions, role: str,  # noqa: ANN001, ANN201 - can.BusABC
                  clock_ids: Iterable[int] = ()):
    """``bus`` itself without faults, else a FaultInjectingBus with the role's salt.

    The wrapper's clock is ``time.perf_counter`` (the runs' common clock), so fault
    event times compare with the run's t0. ``clock_ids``: frames the node receives
    only as the clock of a lockstep run (its ``clock_ids``; the node is not their
    receiver in the DBC). No receive fault touches them, in either mode: they pass
    untouched, count in no fault's frame index or window and use none of its random
    draws (hil.faults.injector.FaultInjectingBus ``rx_exempt``).
    """
    plan = options.fault_plan
    if plan is None:
        return bus
    import time

    from hil.faults.injector import FaultInjectingBus

    return FaultInjectingBus(bus, plan, salt=ROLE_SALT.get(role, 0), clock=time.perf_counter,
                             rx_exempt=clock_ids)


def make_plant(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.corner
    from hil.nodes.corner import CornerNode

    return CornerNode.create(options)


def make_ecu(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.ecu
    from hil.nodes.ecu import EcuNode

    return EcuNode.create(options)


def make_vcu(options: NodeOptions):  # noqa: ANN201 - see hil.nodes.vcu
    from hil.nodes.vcu import VcuNode

    return VcuNode(get_scenario(options.scenario), options.cycles, options.period_s)


#: the DBC's node names (``BU_``, a frame's sender) -> the role names of the nodes
ROLE_OF_DBC_NODE: dict[str, str] = {"EMB_CORNER": "plant", "EMB_ECU": "ecu", "VCU": "vcu"}

#: the product's nodes; benchmark nodes plug in by entry point (group NODE_ENTRY_POINTS)
BUILTIN_NODES: dict[str, Callable[[NodeOptions], object]] = {
    "plant": make_plant,
    "ecu": make_ecu,
    "vcu": make_vcu,
}
NODE_ENTRY_POINTS = "emb_hil.nodes"


def _plugin_nodes() -> dict[str, Callable[[NodeOptions], object]]:
    """Node factories of installed plugins: entry points ``name = module:factory`` in the
    group ``emb_hil.nodes``; a plugin cannot replace a built-in node."""
    found: dict[str, Callable[[NodeOptions], object]] = {}
    for ep in entry_points(group=NODE_ENTRY_POINTS):
        if ep.name in BUILTIN_NODES:
            raise RuntimeError(f"entry point {ep.value}: node {ep.name!r} is built in")
        found[ep.name] = _lazy(ep)
    return found


def _lazy(ep: EntryPoint) -> Callable[[NodeOptions], object]:
    def make(options: NodeOptions) -> object:
        return ep.load()(options)

    return make


class _NodeFactories(Mapping[str, Callable[[NodeOptions], object]]):
    """The built-in nodes, then the plugins': a built-in role is found without reading
    the installed distributions' entry points (about 35 ms of every node's start-up);
    any other lookup, iteration or ``len`` reads them once."""

    def __init__(self) -> None:
        self._all: dict[str, Callable[[NodeOptions], object]] | None = None

    def _nodes(self) -> dict[str, Callable[[NodeOptions], object]]:
        if self._all is None:
            self._all = {**BUILTIN_NODES, **_plugin_nodes()}
        return self._all

    def __getitem__(self, role: str) -> Callable[[NodeOptions], object]:
        if role in BUILTIN_NODES:
            return BUILTIN_NODES[role]
        return self._nodes()[role]

    def __contains__(self, role: object) -> bool:
        return role in BUILTIN_NODES or role in self._nodes()

    def __iter__(self) -> Iterator[str]:
        return iter(self._nodes())

    def __len__(self) -> int:
        return len(self._nodes())


#: role name -> factory(options) -> node logic (built-in nodes, then plugins')
NODE_FACTORIES: Mapping[str, Callable[[NodeOptions], object]] = _NodeFactories()

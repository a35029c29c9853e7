"""Where the three nodes of a run live: separate OS processes, or threads (debug).

Both hosts have the same life cycle, driven by :mod:`hil.run.loop`:
``start()`` -> ``wait_ready()`` -> ``go()`` -> (``failures()`` while running) ->
``stop()`` which returns each node's stats (frame counts, node stats, timing).

:class:`ProcessNodes` starts ``python -m hil.nodes.main ROLE ...`` under the run's
:class:`hil.process.supervisor.Supervisor`; readiness and the start signal are files in the
run's work directory (the nodes open the bus, warm up, write their ready file, then
wait for the go file, so no frame is sent before every node listens).
:class:`ThreadNodes` runs the same :class:`hil.nodes.base.NodeRunner` objects on
python-can ``virtual`` buses inside this process (``--bus virtual``).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
from hil.nodes.base import BusLost, NodeRunner
from hil.nodes.corner import COMPILING_NOTICE
from hil.nodes.factory import NODE_FACTORIES, NodeOptions
from hil.timing.placement import Plan, cpus_argv
from hil.process.supervisor import Child, ChildExit, Supervisor, wait_for_files

ROLES = ("plant", "ecu", "vcu")
NODE_MODULE = "hil.nodes.main"


class NodeFailed(RuntimeError):
    """A node died or did not come up; the message names it and its exit code."""


#: how often `wait_ready` looks at the nodes' logs for what a slow node says it is doing
NOTICE_AFTER_S = 0.5


class ProcessNodes:
    """The nodes as supervised child processes."""

    def __init__(
        self,
        supervisor: Supervisor,
        spec: BusSpec,
        mode: str,
        options: NodeOptions,
        workdir: Path,
        roles: Sequence[str] = ROLES,
        ready_timeout_s: float = 90.0,
        placement: Plan | None = None,
        spin_s: Mapping[str, float] | None = None,
    ) -> None:
        self.supervisor = supervisor
        self.placement = dict(placement or {})  # role -> CPUs (hil.timing.placement)
        # role -> how long it busy-polls for a frame in lockstep (hil.timing.placement.lockstep_spin)
        self.spin_s = dict(spin_s or {})
        self.spec = spec
        self.mode = mode
        self.options = options
        self.workdir = Path(workdir)
        self.roles = tuple(roles)
        self.ready_timeout_s = ready_timeout_s
        self.children: dict[str, Child] = {}
        self.go_file = self.workdir / "go"

    def _paths(self, role: str) -> tuple[Path, Path]:
        return self.workdir / f"{role}.ready", self.workdir / f"{role}.stats.json"

    def start(self) -> None:
        for role in self.roles:
            ready, stats = self._paths(role)
            argv = [
                role,
                "--mode", self.mode,
                *self.spec.to_argv(),
                *self.options.to_argv(),
                "--ready-file", str(ready),
                "--go-file", str(self.go_file),
                "--stats", str(stats),
            ]
            if role in self.placement:
                argv += ["--cpus", cpus_argv(self.placement[role])]
            if self.mode == "lockstep" and self.spin_s.get(role, 0.0) > 0:
                argv += ["--lockstep-spin", repr(self.spin_s[role])]
            self.children[role] = self.supervisor.start(role, NODE_MODULE, argv)

    def _describe_failures(self, exits: Sequence[ChildExit]) -> str:
        parts = []
        for e in exits:
            tail = self.children[e.name].log_tail(3) if e.name in self.children else ""
            parts.append(e.describe() + (f": {tail}" if tail else ""))
        return "; ".join(parts)

    def wait_ready(self) -> None:
        """Wait for every node's ready file. A node that says it compiles (the plant's
        :data:`~hil.nodes.corner.COMPILING_NOTICE`, first run after an install) is
        shown on stderr once (the logs are looked at every :data:`NOTICE_AFTER_S`), so a long start is explained."""
        paths = [self._paths(r)[0] for r in self.roles]
        children = list(self.children.values())
        deadline = time.monotonic() + self.ready_timeout_s
        shown = False
        while True:
            left_s = deadline - time.monotonic()
            missing = wait_for_files(paths, max(0.0, min(NOTICE_AFTER_S, left_s)), children)
            if not missing or left_s <= NOTICE_AFTER_S or self.failures():
                break
            if not shown and any(COMPILING_NOTICE in c.log_tail(3).splitlines() for c in children):
                print(COMPILING_NOTICE, file=sys.stderr, flush=True)
                shown = True
        dead = self.failures()
        if dead:
            raise NodeFailed(self._describe_failures(dead))
        if missing:
            names = ", ".join(p.stem for p in missing)
            raise NodeFailed(f"nodes not ready after {self.ready_timeout_s:.0f} s: {names}")

    def go(self, t0_s: float) -> None:
        """Start signal; ``t0_s`` (time.perf_counter, system-wide CLOCK_MONOTONIC on
        Linux) is the common origin of the realtime schedules."""
        tmp = self.go_file.with_suffix(".tmp")
        tmp.write_text(repr(t0_s))
        tmp.replace(self.go_file)

    def failures(self) -> list[ChildExit]:
        """Nodes that exited without being asked (any exit code)."""
        return [e for e in self.supervisor.poll() if e.name in self.roles and not e.requested]

    def describe(self, exits: Sequence[ChildExit]) -> str:
        return self._describe_failures(exits)

    def stop(self) -> dict[str, dict]:
        self.supervisor.stop_all(children=[self.children[r] for r in self.roles if r in self.children])
        stats: dict[str, dict] = {}
        for role in self.roles:
            path = self._paths(role)[1]
            if path.exists():
                stats[role] = json.loads(path.read_text())
        return stats


class ThreadNodes:
    """The nodes as threads of this process, each on its own virtual bus."""

    def __init__(
        self, spec: BusSpec, mode: str, options: NodeOptions, roles: Sequence[str] = ROLES
    ) -> None:
        self.spec = spec
        self.mode = mode
        self.options = options
        self.roles = tuple(roles)
        self.stop_event = threading.Event()
        self.go_event = threading.Event()
        self.t0_s: float | None = None
        self.runners: dict[str, NodeRunner] = {}
        self.threads: dict[str, threading.Thread] = {}
        self.errors: dict[str, BaseException] = {}
        self._reported: set[str] = set()

    def start(self) -> None:
        for role in self.roles:
            node = NODE_FACTORIES[role](self.options)
            bus = open_bus(self.spec, can_filters=id_filters(node.rx_ids))
            runner = NodeRunner(
                node,
                bus,
                stop=self.stop_event,
                spin_s=0.0,  # threads share the GIL: a spinning ECU would stall the others
            )
            self.runners[role] = runner
            thread = threading.Thread(target=self._body, args=(role,), name=f"node-{role}")
            self.threads[role] = thread
            thread.start()

    def _body(self, role: str) -> None:
        runner = self.runners[role]
        try:
            self.go_event.wait(60.0)
            if not self.stop_event.is_set():
                runner.run(self.mode, self.t0_s)
        except (BusLost, Exception) as err:  # reported by failures()
            self.errors[role] = err
        finally:
            close_bus(runner.bus)

    def wait_ready(self) -> None:
        return None

    def go(self, t0_s: float) -> None:
        self.t0_s = t0_s
        self.go_event.set()

    def failures(self) -> list[ChildExit]:
        out = []
        for role, err in list(self.errors.items()):
            if role not in self._reported:
                self._reported.add(role)
                out.append(ChildExit(role, 0, 1, False))
        return out

    def describe(self, exits: Sequence[ChildExit]) -> str:
        return "; ".join(f"node {e.name} (thread) failed: {self.errors.get(e.name)!r}" for e in exits)

    def stop(self) -> dict[str, dict]:
        self.stop_event.set()
        self.go_event.set()
        for thread in self.threads.values():
            thread.join(10.0)
        return {role: r.stats() for role, r in self.runners.items()}

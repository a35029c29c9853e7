"""Worst-case stack of the firmware's entry points, per call path.

GCC writes, per object, a ``.su`` file (``file:line:col:function<TAB>bytes<TAB>kind``:
the frame of every function, ``static`` when it is a compile-time constant) and with
``-fcallgraph-info=su`` a ``.ci`` file (VCG graph: a node per function defined or
called, an edge per call, frames in the labels). The worst stack of a function is its
frame plus the worst of its callees; the firmware has no recursion, so the graph is a
DAG and the maximum over call paths is exact for the code GCC compiled. Functions the
firmware calls but does not define (newlib's memcpy, libgcc's helpers) have no .su
entry: their frames and callees come from the linked image's disassembly
(:mod:`hil.firmware.disassembly`), whose call edges are also added to the .ci ones.
An indirect call may reach any function whose address the firmware takes (a relocation
that is not a call: the range-check callbacks of the COM configuration); its stack is
the worst of those. An indirect call with no such function, a callee in no object and
not in the image, or a frame that is not static makes the figure unbounded: listed in
:attr:`StackReport.unbounded`.

Not included: the frame of the caller of the entry point (the product's main loop or
its scheduler) and exception stacking (32 bytes per nested exception on the M4 without
FP context), which depend on the product around the task.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hil.firmware.disassembly import Function

_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
_BYTES = re.compile(r"^(\d+) bytes \(([^)]*)\)$")
INDIRECT = "__indirect_call"


@dataclass(frozen=True)
class FunctionStack:
    """One function: its own frame and the worst stack of a call through it."""

    name: str
    where: str  # file:line:col, or "disassembly" for library code
    frame_bytes: int
    worst_bytes: int  # frame + worst callee path
    path: tuple[str, ...]  # the worst call path, this function first


@dataclass
class StackReport:
    functions: dict[str, FunctionStack] = field(default_factory=dict)
    unbounded: list[str] = field(default_factory=list)  # why a figure is not an upper bound
    indirect_targets: list[str] = field(default_factory=list)  # what an indirect call may reach

    def worst(self, root: str) -> FunctionStack:
        return self.functions[root]

    def top(self, n: int) -> list[FunctionStack]:
        """The n functions with the largest worst-case stack."""
        return sorted(self.functions.values(), key=lambda f: (-f.worst_bytes, f.name))[:n]


def parse_su(paths: Iterable[Path]) -> dict[str, tuple[int, str]]:
    """``file:line:col:function`` -> (frame bytes, kind) of every .su file."""
    frames: dict[str, tuple[int, str]] = {}
    for path in paths:
        for line in path.read_text().splitlines():
            where, size, kind = line.rsplit("\t", 2)
            frames[where] = (int(size), kind)
    return frames


@dataclass
class _Node:
    name: str
    where: str
    frame_bytes: int | None  # None: declared only (called, defined elsewhere)
    kind: str
    calls: set[str] = field(default_factory=set)


def parse_ci(paths: Iterable[Path], su: Mapping[str, tuple[int, str]]) -> dict[str, _Node]:
    """The functions the .ci files define (frames from ``su``), with their callees.

    A callee named in a .ci file that also defines it (a static function) is that
    file's function; names defined in two files are kept apart as ``file:name``.
    """
    per_file: list[tuple[dict[str, _Node], list[tuple[str, str]]]] = []
    defined_in: dict[str, int] = {}
    for path in paths:
        text = path.read_text()
        nodes: dict[str, _Node] = {}
        for title, label in _NODE.findall(text):
            lines = label.split("\\n")
            if len(lines) >= 3 and (m := _BYTES.match(lines[2])):
                where = lines[1]
                size, kind = su.get(f"{where}:{title}", (int(m.group(1)), m.group(2)))
                nodes[title] = _Node(title, where, size, kind)
                defined_in[title] = defined_in.get(title, 0) + 1
        per_file.append((nodes, _EDGE.findall(text)))
    graph: dict[str, _Node] = {}

    def key(name: str, nodes: Mapping[str, _Node]) -> str:
        if name in nodes and defined_in.get(name, 0) > 1:
            return f"{nodes[name].where.split(':')[0]}:{name}"
        return name

    for nodes, edges in per_file:
        for name, node in nodes.items():
            graph[key(name, nodes)] = node
        for src, dst in edges:
            graph[key(src, nodes)].calls.add(key(dst, nodes))
    return graph


def short_name(name: str) -> str:
    """``/path/ecu.c:helper`` (a static function in the .ci files) -> ``ecu.c:helper``."""
    where, _, fn = name.rpartition(":")
    return f"{Path(where).name}:{fn}" if where else name


def analyse(ci_files: Sequence[Path], su_files: Sequence[Path],
            image: Mapping[str, Function], address_taken: Iterable[str] = ()) -> StackReport:
    """Worst-case stack of every function of the firmware and of the library code it
    calls; ``image``: the linked image's functions (:func:`disassembly.functions`);
    ``address_taken``: the symbols whose address the firmware takes
    (:func:`disassembly.address_taken`)."""
    graph = parse_ci(ci_files, parse_su(su_files))
    by_symbol: dict[str, list[str]] = {}  # symbol name -> graph keys (statics: file:name)
    for key in graph:
        by_symbol.setdefault(key.rpartition(":")[2], []).append(key)

    def resolve(symbol: str) -> str:
        keys = by_symbol.get(symbol, [])
        return keys[0] if len(keys) == 1 else symbol

    report = StackReport()
    for name, node in graph.items():
        if node.kind != "static":
            report.unbounded.append(f"{name}: frame {node.kind}")
        symbol = name.rpartition(":")[2]
        if symbol in image:  # calls the compiler made that the .ci does not show
            node.calls |= {resolve(c) for c in image[symbol].calls}
    targets = sorted({resolve(s) for s in address_taken} & (set(graph) | set(image)))
    memo: dict[str, FunctionStack] = {}

    def visit(name: str, stack: tuple[str, ...]) -> FunctionStack:
        if name in memo:
            return memo[name]
        if name in stack:
            raise ValueError(f"recursion: {' -> '.join((*stack, name))}")
        if name == INDIRECT and not targets:
            report.unbounded.append(f"{stack[-1]}: indirect call, no address-taken function")
            return FunctionStack(name, "indirect", 0, 0, (name,))
        if name == INDIRECT:  # any function whose address is taken
            frame, where, calls = 0, "indirect call", set(targets)
        elif name in graph:
            frame, where, calls = graph[name].frame_bytes or 0, graph[name].where, graph[name].calls
        elif name in image:
            fn = image[name]
            frame, where, calls = fn.frame_bytes, "disassembly", fn.calls
            if fn.indirect_calls:
                report.unbounded.append(f"{name}: {fn.indirect_calls} indirect calls")
        else:
            report.unbounded.append(f"{name}: not in the image (called from {stack[-1]})")
            return FunctionStack(name, "unknown", 0, 0, (name,))
        callees = [visit(c, (*stack, name)) for c in sorted(calls)]
        deepest = max(callees, key=lambda f: f.worst_bytes, default=None)
        result = FunctionStack(name, where, frame, frame + (deepest.worst_bytes if deepest else 0),
                               (name, *(deepest.path if deepest else ())))
        memo[name] = result
        return result

    for name in sorted(graph):
        report.functions[name] = visit(name, ())
    for name in sorted(memo):
        report.functions.setdefault(name, memo[name])
    report.functions.pop(INDIRECT, None)
    report.indirect_targets = targets
    return report

"""What a compiled XLA program costs: XLA's own cost model with every while loop at its trip
count, and a count of the elementwise operations in the optimised HLO text.

XLA's ``HloCostAnalysis`` (the numbers of ``compiled.cost_analysis()``) counts ``flops`` (every
elementwise operation that is not a transcendental, of any dtype — integer and bitwise
operations, compares, selects and conversions included — one per element; a multiply-add is
2), ``transcendentals`` (sin, cos, atan2, exp, log, sqrt, rsqrt, pow, tanh, ... one per element)
and ``bytes accessed`` (operands + results of every top-level instruction, a fusion's reads and
writes once: the traffic between kernels, not inside them).  It counts the body of a ``while``
loop **once** (``HloCostAnalysis::HandleWhile``), whatever its trip count.  :func:`loop_cost`
asks XLA for the cost of every loop body and condition separately (each as the entry of a
module of its own) and puts ``trip x body + (trip + 1) x condition`` in place of the single
count, recursively for nested loops.

:func:`hlo_op_counts` reads the HLO text itself: each elementwise opcode's elements times the
executions of its computation (trip counts, fusions, reductions).  Its non-transcendental total
is XLA's ``flops`` convention; :func:`op_summary` says what the flops are.  :func:`step_counts`
divides both by the vehicle-control-steps of a compiled chunk program.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import jax
from jaxlib import _hlo, _jax  # XLA's HLO parser and cost analysis of a module text (see xla_cost)

__all__ = [
    "TRANSCENDENTAL_OPS",
    "Cost",
    "Instruction",
    "Computation",
    "parse_hlo",
    "module_text",
    "xla_cost",
    "loop_cost",
    "hlo_op_counts",
    "OpSummary",
    "op_summary",
    "StepCounts",
    "step_counts",
]


#: the opcodes XLA's HloCostAnalysis counts as transcendentals (HandleElementwiseOp)
TRANSCENDENTAL_OPS = frozenset(
    "acosh erf exponential log logistic power sqrt cbrt rsqrt tanh sine cosine exponential-minus-one "
    "log-plus-one atan2 tan".split()
)
_ARITH_OPS = frozenset(
    "add subtract multiply divide remainder maximum minimum negate abs floor ceil sign clamp "
    "round-nearest-afz round-nearest-even".split()
)
_BITWISE_OPS = frozenset("and or xor not shift-left shift-right-logical shift-right-arithmetic popcnt clz".split())
_SELECT_OPS = frozenset("compare select is-finite".split())
_CONVERT_OPS = frozenset(["convert", "bitcast-convert"])  # XLA counts both as flops


@dataclass(frozen=True)
class Cost:
    """Work of a program (or per step, or per second): floating-point operations in XLA's
    convention, transcendental calls, bytes accessed."""

    flops: float
    transcendentals: float
    bytes: float

    def __add__(self, other: Cost) -> Cost:
        return Cost(self.flops + other.flops, self.transcendentals + other.transcendentals, self.bytes + other.bytes)

    def __sub__(self, other: Cost) -> Cost:
        return self + other.scaled(-1.0)

    def scaled(self, k: float) -> Cost:
        return Cost(self.flops * k, self.transcendentals * k, self.bytes * k)


_FIELDS = ("flops", "transcendentals", "bytes")

# ----------------------------------------------------------------------------- HLO text


@dataclass(frozen=True)
class Instruction:
    """One HLO instruction: result ``dtype`` and ``elements``, the computations it calls."""

    name: str
    opcode: str
    dtype: str
    elements: int
    operands: tuple[str, ...]
    calls: tuple[str, ...]  # fused / called / applied computations (not a while's)
    body: str | None = None
    condition: str | None = None
    trip: int | None = None


@dataclass(frozen=True)
class Computation:
    name: str
    entry: bool
    text: str  # its lines, header to closing brace
    instructions: tuple[Instruction, ...]


_HEADER = re.compile(r"^(ENTRY\s+)?%([^\s(]+)\s*\(")
_INSTR = re.compile(r"^\s*(?:ROOT\s+)?%([^\s=]+)\s*=\s*")
_ARRAY = re.compile(r"^([a-z]+[0-9]*)\[([0-9,]*)\]")
_TRIP = re.compile(r'"known_trip_count":\{"n":"(\d+)"\}')


def _balanced(s: str, i: int) -> int:
    """Index just past the bracket group opening at ``s[i]``."""
    pairs = {"(": ")", "{": "}", "[": "]"}
    depth, close = 0, pairs[s[i]]
    for j in range(i, len(s)):
        if s[j] == s[i]:
            depth += 1
        elif s[j] == close:
            depth -= 1
            if depth == 0:
                return j + 1
    raise ValueError(f"unbalanced HLO text: {s[i : i + 80]!r}")


def _instruction(line: str) -> Instruction | None:
    m = _INSTR.match(line)
    if not m:
        return None
    rest = line[m.end() :]
    if rest.startswith("("):  # tuple result
        end = _balanced(rest, 0)
        dtype, elements = "tuple", 0
    else:
        end = rest.index(" ")
        a = _ARRAY.match(rest)
        dtype = a.group(1) if a else rest[:end]
        dims = [int(d) for d in a.group(2).split(",") if d] if a else []
        elements = math.prod(dims)
    rest = rest[end:].lstrip()
    op = re.match(r"([\w\-]+)\(", rest)
    if not op:
        return None
    args_end = _balanced(rest, op.end() - 1)
    operands = tuple(re.findall(r"%([^\s,)]+)", rest[op.end() : args_end - 1]))
    attrs = rest[args_end:]
    calls = re.findall(r"(?:calls|to_apply)=%([^\s,}]+)", attrs)
    for group in re.findall(r"(?:branch_computations|called_computations)=\{([^}]*)\}", attrs):
        calls += re.findall(r"%([^\s,}]+)", group)
    body = re.search(r"body=%([^\s,}]+)", attrs)
    cond = re.search(r"condition=%([^\s,}]+)", attrs)
    trip = _TRIP.search(attrs)
    return Instruction(
        name=m.group(1),
        opcode=op.group(1),
        dtype=dtype,
        elements=elements,
        operands=operands,
        calls=tuple(calls),
        body=body.group(1) if body else None,
        condition=cond.group(1) if cond else None,
        trip=int(trip.group(1)) if trip else None,
    )


def parse_hlo(text: str) -> tuple[str, dict[str, Computation]]:
    """(preamble, computations by name) of an HLO module's text (``compiled.as_text()``)."""
    lines = text.splitlines()
    comps: dict[str, Computation] = {}
    preamble: list[str] = []
    i = 0
    while i < len(lines):
        h = _HEADER.match(lines[i])
        if not h:
            if not comps:
                preamble.append(lines[i])
            i += 1
            continue
        j = i
        while lines[j] != "}":
            j += 1
        body = lines[i : j + 1]
        instrs = tuple(x for x in (_instruction(ln) for ln in body[1:-1]) if x is not None)
        comps[h.group(2)] = Computation(h.group(2), bool(h.group(1)), "\n".join(body), instrs)
        i = j + 1
    return "\n".join(preamble), comps


def _entry(comps: Mapping[str, Computation]) -> str:
    return next(c.name for c in comps.values() if c.entry)


def _callees(c: Computation, *, loops: bool) -> list[str]:
    out: list[str] = []
    for ins in c.instructions:
        out += ins.calls
        if loops:
            out += [n for n in (ins.body, ins.condition) if n]
    return out


def _reachable(comps: Mapping[str, Computation], root: str, *, loops: bool = True) -> set[str]:
    seen, todo = set(), [root]
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            todo += _callees(comps[n], loops=loops)
    return seen


def module_text(preamble: str, comps: Mapping[str, Computation], root: str) -> str:
    """A module whose entry is computation ``root`` (with everything it calls)."""
    keep = _reachable(comps, root)
    head, *rest = preamble.split("\n")
    head = head.replace("is_scheduled=true, ", "")
    k = head.find("entry_computation_layout=")
    if k >= 0:  # the entry's layout changes with the entry
        end = _balanced(head, k + len("entry_computation_layout="))
        head = head[:k] + head[end:].lstrip(", ")
    body = []
    for c in comps.values():
        if c.name in keep:
            t = c.text[len("ENTRY ") :] if c.entry else c.text
            body.append("ENTRY " + t if c.name == root else t)
    return "\n".join([head.rstrip(", "), *rest, *body]) + "\n"


def xla_cost(text: str) -> Cost:
    """XLA's HloCostAnalysis of an HLO module text, as ``compiled.cost_analysis()`` reports it
    (every while body counted once).  Uses jaxlib's module parser and cost analysis (not a
    public JAX API: ``compiled.cost_analysis()`` offers no way to ask for one computation)."""
    d = _jax.hlo_module_cost_analysis(jax.devices()[0].client, _hlo.hlo_module_from_text(text))
    return Cost(float(d.get("flops", 0.0)), float(d.get("transcendentals", 0.0)), float(d.get("bytes accessed", 0.0)))


def loop_cost(text: str, *, cost: Callable[[str], Cost] = xla_cost) -> Cost:
    """The cost of one run of the module ``text`` with every while loop counted at its trip
    count: ``cost(C)`` (XLA, each nested body once) minus each nested loop's single count plus
    ``trip x body + (trip + 1) x condition``, recursively.  A loop without a known trip count
    raises ``ValueError``."""
    preamble, comps = parse_hlo(text)
    memo: dict[str, Cost] = {}
    memo_once: dict[str, Cost] = {}

    def once(name: str) -> Cost:
        if name not in memo_once:
            memo_once[name] = cost(module_text(preamble, comps, name))
        return memo_once[name]

    def true(name: str) -> Cost:
        if name in memo:
            return memo[name]
        total = once(name)
        for sub in sorted(_reachable(comps, name, loops=False)):
            for ins in comps[sub].instructions:
                if ins.opcode != "while":
                    continue
                if ins.trip is None:
                    raise ValueError(f"while {ins.name}: no known trip count")
                total = total - once(ins.body) - once(ins.condition)
                total = total + true(ins.body).scaled(ins.trip) + true(ins.condition).scaled(ins.trip + 1)
        memo[name] = total
        return total

    return true(_entry(comps))


def _executions(comps: Mapping[str, Computation]) -> dict[str, float]:
    """How many times each computation runs per program run (a fusion's computation: once per
    call; a reduce's: once per combined element; a while's: at its trip count)."""
    count: dict[str, float] = {}

    def visit(name: str, k: float) -> None:
        count[name] = count.get(name, 0.0) + k
        c = comps[name]
        sizes = {i.name: i.elements for i in c.instructions}
        for ins in c.instructions:
            if ins.opcode == "while":
                visit(ins.body, k * ins.trip if ins.trip is not None else math.nan)
                visit(ins.condition, k * (ins.trip + 1) if ins.trip is not None else math.nan)
            elif ins.opcode in ("reduce", "reduce-window", "map", "scatter", "sort", "select-and-scatter"):
                if ins.opcode == "reduce":
                    n_in = sum(sizes.get(o, 0) for o in ins.operands[: len(ins.operands) // 2])
                    per = max(n_in - max(ins.elements, 1), 0)
                else:
                    per = ins.elements if ins.opcode == "map" else 0  # others: not counted
                for sub in ins.calls:
                    visit(sub, k * per)
            else:
                for sub in ins.calls:
                    visit(sub, k)

    visit(_entry(comps), 1.0)
    return count


def hlo_op_counts(text: str) -> dict[str, float]:
    """Elements computed per program run by each elementwise opcode of the HLO ``text``,
    keyed ``"opcode:dtype"`` (trip counts, fusions and reductions applied)."""
    _, comps = parse_hlo(text)
    out: dict[str, float] = {}
    for name, k in _executions(comps).items():
        for ins in comps[name].instructions:
            if ins.opcode in TRANSCENDENTAL_OPS | _ARITH_OPS | _BITWISE_OPS | _SELECT_OPS | _CONVERT_OPS:
                key = f"{ins.opcode}:{ins.dtype}"
                out[key] = out.get(key, 0.0) + k * max(ins.elements, 1)
    return out


@dataclass(frozen=True)
class OpSummary:
    """:func:`hlo_op_counts` grouped (elements computed): floating-point arithmetic, integer
    arithmetic and bitwise operations, compare/select, conversions, transcendentals; ``flops``
    = the non-transcendental total (XLA's convention); ``by_opcode``: the floating-point
    add/subtract/multiply/divide and each transcendental opcode."""

    float_arith: float
    int_bitwise: float
    compare_select: float
    convert: float
    transcendentals: float
    flops: float
    by_opcode: dict[str, float]

    def scaled(self, k: float) -> OpSummary:
        return OpSummary(
            *(getattr(self, f) * k for f in ("float_arith", "int_bitwise", "compare_select", "convert")),
            self.transcendentals * k,
            self.flops * k,
            {op: n * k for op, n in self.by_opcode.items()},
        )


def op_summary(counts: Mapping[str, float]) -> OpSummary:
    """The :class:`OpSummary` of :func:`hlo_op_counts`."""
    g = dict.fromkeys(("float_arith", "int_bitwise", "compare_select", "convert", "transcendentals"), 0.0)
    single: dict[str, float] = {}
    for key, n in counts.items():
        op, dtype = key.split(":")
        if op in TRANSCENDENTAL_OPS:
            g["transcendentals"] += n
        elif op in _SELECT_OPS:
            g["compare_select"] += n
        elif op in _CONVERT_OPS:
            g["convert"] += n
        elif op in _BITWISE_OPS or not dtype.startswith(("f", "bf")):
            g["int_bitwise"] += n
        else:
            g["float_arith"] += n
        if op in TRANSCENDENTAL_OPS or (op in ("divide", "multiply", "add", "subtract") and dtype.startswith("f")):
            single[op] = single.get(op, 0.0) + n
    flops = g["float_arith"] + g["int_bitwise"] + g["compare_select"] + g["convert"]
    return OpSummary(**g, flops=flops, by_opcode=dict(sorted(single.items())))


def _main_scan(comps: Mapping[str, Computation], samples: int) -> Instruction | None:
    """The while loop over the control samples (trip count ``samples``, outermost)."""
    loops = [i for c in comps.values() for i in c.instructions if i.opcode == "while" and i.trip == samples]
    return loops[0] if len(loops) == 1 else None


@dataclass(frozen=True)
class StepCounts:
    """Per vehicle-control-step counts of a compiled chunk program: XLA's cost with the loops at
    their trip counts (``per_step``), as ``cost_analysis()`` returns it (``as_reported_per_step``:
    each loop body once), the share of ``per_step`` inside the scan over the samples
    (``scan_share``, as fractions; ``None`` if that loop is not found) and the HLO op count."""

    per_step: Cost
    as_reported_per_step: Cost
    scan_share: Cost | None
    hlo_ops_per_step: OpSummary
    vehicles_per_device: int
    samples: int


def step_counts(compiled: Any, *, vehicles: int, samples: int) -> StepCounts:
    """The :class:`StepCounts` of a compiled chunk program of ``vehicles`` vehicles (per device)
    over ``samples`` control samples."""
    text = compiled.as_text()
    steps = float(vehicles * samples)
    total = loop_cost(text)
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    reported = Cost(float(ca.get("flops", 0)), float(ca.get("transcendentals", 0)), float(ca.get("bytes accessed", 0)))
    preamble, comps = parse_hlo(text)
    scan = _main_scan(comps, samples)
    share = None
    if scan is not None:
        body = loop_cost(module_text(preamble, comps, scan.body)).scaled(scan.trip)
        share = Cost(*(getattr(body, f) / getattr(total, f) if getattr(total, f) else 0.0 for f in _FIELDS))
    return StepCounts(
        per_step=total.scaled(1 / steps),
        as_reported_per_step=reported.scaled(1 / steps),
        scan_share=share,
        hlo_ops_per_step=op_summary(hlo_op_counts(text)).scaled(1 / steps),
        vehicles_per_device=vehicles,
        samples=samples,
    )

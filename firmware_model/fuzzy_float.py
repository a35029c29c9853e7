"""Float reference of the fuzzy controller: the design-time oracle.

Mamdani inference exactly as the design states it: the input (clamp-force error, N)
is saturated to the input universe, each rule fires with the input set's membership,
each output set is clipped at its firing strength (min implication), the clipped sets
are combined by max, and the output (motor voltage, V) is the centroid of that union
over the output universe. The centroid is computed exactly: the union is piecewise
linear, so the universe is split at every foot, clip point and crossing of the
clipped triangles' edges and each linear piece is integrated in closed form. There is
no sampled universe, and because the input saturates and the design's coverage check
leaves no gaps, at least one rule always fires.
"""

from __future__ import annotations

from collections.abc import Sequence

from firmware_model.fixedpoint import saturate
from firmware_model.fuzzy_design import SET_NAMES, FuzzyDesign, Triangle
from firmware_model.scaling import FORCE_ERROR_LSB_N, VOLTAGE


def clipped_centroid(
    sets: Sequence[Triangle], weights: Sequence[float], lo: float, hi: float
) -> float:
    """Centroid over ``[lo, hi]`` of ``max_j min(weights[j], sets[j](y))``, exactly.

    Raises ValueError when the union has no area (no set fired inside [lo, hi]).
    """
    fired = [(tri, w) for tri, w in zip(sets, weights) if w > 0.0]
    # Linear pieces (y0, y1, slope, intercept) of every clipped triangle.
    pieces: list[tuple[float, float, float, float]] = []
    for tri, w in fired:
        left = tri.a + w * (tri.b - tri.a)
        right = tri.c - w * (tri.c - tri.b)
        if tri.b > tri.a:
            pieces.append((tri.a, left, 1.0 / (tri.b - tri.a), -tri.a / (tri.b - tri.a)))
        pieces.append((left, right, 0.0, w))
        if tri.c > tri.b:
            pieces.append((right, tri.c, -1.0 / (tri.c - tri.b), tri.c / (tri.c - tri.b)))
    points = {lo, hi}
    for y0, y1, _, _ in pieces:
        points.update((y0, y1))
    for i, (p0, p1, ps, pi) in enumerate(pieces):
        for q0, q1, qs, qi in pieces[i + 1 :]:
            if ps != qs:
                y = (qi - pi) / (ps - qs)
                if max(p0, q0) < y < min(p1, q1):
                    points.add(y)
    grid = sorted(p for p in points if lo <= p <= hi)

    def union(y: float) -> float:
        return max(min(w, tri.membership(y)) for tri, w in fired) if fired else 0.0

    area = 0.0
    moment = 0.0
    for p, q in zip(grid, grid[1:]):
        h = q - p
        mid = 0.5 * (p + q)
        # The union is linear on (p, q); sampling inside the interval keeps vertical
        # edges (shoulders) at p or q out of the integral.
        m_mid = union(mid)
        slope = (union(q - 0.25 * h) - union(p + 0.25 * h)) / (0.5 * h)
        area += h * m_mid
        moment += h * mid * m_mid + slope * h * h * h / 12.0
    if area <= 0.0:
        raise ValueError("no rule fired inside the output universe")
    return moment / area


class FloatFuzzyController:
    """The design evaluated in float (the oracle for the integer ECU controller)."""

    def __init__(self, design: FuzzyDesign) -> None:
        self.design = design
        self._in_sets = design.input.sets
        self._out_sets = design.output.sets
        self._rule_out = tuple(SET_NAMES.index(name) for name in design.rules)

    def firing_strengths(self, force_error_n: float) -> tuple[float, ...]:
        """Firing strength of each output set NB..PB (input saturated first)."""
        x = min(max(force_error_n, self.design.input.lo), self.design.input.hi)
        strengths = [0.0] * len(SET_NAMES)
        for tri, out in zip(self._in_sets, self._rule_out):
            mu = tri.membership(x)
            if mu > strengths[out]:
                strengths[out] = mu
        return tuple(strengths)

    def voltage_v(self, force_error_n: float) -> float:
        """Motor voltage (V) for a clamp-force error (N, request - measured)."""
        out = self.design.output
        return clipped_centroid(self._out_sets, self.firing_strengths(force_error_n),
                                out.lo, out.hi)

    def step(self, force_error_raw: int) -> int:
        """Raw controller protocol: force error raw (1 N) -> voltage raw (0.01 V).

        Float arithmetic inside; the result is rounded to the voltage signal (half
        away from zero) and saturated to its valid range, like any command on the bus.
        """
        raw = VOLTAGE.physical_to_raw(self.voltage_v(force_error_raw * FORCE_ERROR_LSB_N))
        return saturate(raw, VOLTAGE.valid_min, VOLTAGE.valid_max)

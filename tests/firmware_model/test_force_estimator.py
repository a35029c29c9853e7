"""The clamp-force estimator: the calibration before an anchor, the anchor and the slope
learned from healthy samples, a new application forgets them, integers only."""

from __future__ import annotations

import inspect
import re

import pytest

from firmware_model.ecu_config import EcuConfig
from firmware_model.errors import InputError
from firmware_model.force_estimator import FORCE_MAX_RAW, SLOPE_FRAC, ForceEstimator, table_slope_q
from firmware_model.stiffness_table import default_table


@pytest.fixture(scope="module")
def table():
    return default_table()


def contact_raw(table) -> int:
    """The first table position with force (the nominal contact point)."""
    x = table.origin_raw
    while table.force_raw(x) == 0:
        x += 1
    return x


def test_before_any_sample_the_estimate_is_the_calibration(table):
    est = ForceEstimator(table)
    x = contact_raw(table) + 800
    assert est.estimate_raw(x) == table.force_raw(x) > 5000


def test_a_softer_brake_with_another_contact_point_is_learned_from_two_samples(table):
    # a brake 30 % softer than the calibration, touching 50 um later
    nominal_slope = table_slope_q(table, contact_raw(table) + 500) / (1 << SLOPE_FRAC)
    k, x0 = 0.7 * nominal_slope, contact_raw(table) + 500

    def force(x: int) -> int:
        return round(k * (x - x0))

    est = ForceEstimator(table)
    for x in (x0 + 100, x0 + 400):  # 0.7 kN and 2.9 kN: 1 kN apart at least
        est.learn(x, force(x))
    assert est.slope_learned
    for x in (x0 + 400, x0 + 900, x0 + 1500):  # up to 12 kN, extrapolated
        assert abs(est.estimate_raw(x) - force(x)) <= 2
    # the calibration alone would be 30 % and a contact point off
    assert abs(table.force_raw(x0 + 1500) - force(x0 + 1500)) > 4000


def test_the_estimate_passes_through_the_last_healthy_sample(table):
    est = ForceEstimator(table)
    x = contact_raw(table) + 700
    est.learn(x, 6000)
    assert est.estimate_raw(x) == 6000  # anchored, slope still the table's
    assert est.estimate_raw(x + 10) == 6000 + round(table_slope_q(table, x) * 10 / (1 << SLOPE_FRAC))


def test_samples_below_contact_and_a_force_against_the_spindle_teach_nothing(table):
    est = ForceEstimator(table)
    cfg = est.config
    est.learn(contact_raw(table) + 10, cfg.estimator_contact_min_n - 1)
    assert not est.have_anchor
    x = contact_raw(table) + 700
    est.learn(x, 8000)
    est.learn(x + 50, 8000 - 2 * cfg.estimator_learn_min_delta_n)  # further in, less: no slope
    assert not est.slope_learned and est.anchor_force_raw == 8000 - 2 * cfg.estimator_learn_min_delta_n


def test_a_new_application_forgets_anchor_and_slope(table):
    est = ForceEstimator(table)
    x = contact_raw(table) + 300
    est.learn(x, 1000)
    est.learn(x + 300, 4000)
    assert est.have_anchor and est.slope_learned
    est.start_application()
    assert (est.have_anchor, est.slope_learned) == (0, 0)
    assert est.estimate_raw(x + 300) == table.force_raw(x + 300)


def test_later_slopes_are_averaged_in(table):
    est = ForceEstimator(table, EcuConfig(estimator_slope_filter_log2=2))
    x = contact_raw(table) + 300
    est.learn(x, 1000)
    est.learn(x + 100, 2000)  # 10 N per LSB
    first = est.slope_q
    assert first == 10 << SLOPE_FRAC
    est.learn(x + 300, 4400)  # 12 N per LSB since the last one (within the consistency)
    assert est.slope_q == first + ((12 << SLOPE_FRAC) - first) // 4


def test_a_sample_that_disagrees_with_the_spindle_is_not_learned_until_it_persists(table):
    est = ForceEstimator(table)
    cfg = est.config
    x = contact_raw(table) + 300
    est.learn(x, 1000)
    est.learn(x + 100, 2000)  # 10 N per LSB learned
    anchor = (est.anchor_pos_raw, est.anchor_force_raw)
    stuck = 2000 + cfg.estimator_consistency_n + 500  # the spindle says 2 kN
    for _ in range(cfg.estimator_resync_samples):
        est.learn(x + 100, stuck)
        assert (est.anchor_pos_raw, est.anchor_force_raw) == anchor
    est.learn(x + 100, stuck)  # persisted: a brake that changed is followed
    assert est.anchor_force_raw == stuck and est.refused_run == 0


@pytest.mark.parametrize("spindle_raw", [-30_000, 30_000, -(1 << 15), (1 << 15) - 1])
def test_any_position_gives_a_force_in_the_signal_range(table, spindle_raw):
    est = ForceEstimator(table)
    est.learn(contact_raw(table) + 500, 5000)
    assert 0 <= est.estimate_raw(spindle_raw) <= FORCE_MAX_RAW


@pytest.mark.parametrize("field,value", [
    ("estimator_contact_min_n", 0), ("estimator_contact_min_n", 50_001), ("estimator_learn_min_delta_n", 30_000),
    ("estimator_slope_filter_log2", 9), ("estimator_max_step_raw", 60_001),
    ("estimator_contact_min_n", True)])
def test_a_bad_calibration_is_refused(field, value):
    with pytest.raises(InputError, match=field):
        EcuConfig(**{field: value})


def test_the_integer_path_has_no_float_operation():
    for method in (ForceEstimator.learn, ForceEstimator.estimate_raw, table_slope_q):
        source = inspect.getsource(method)
        for pattern in (r"\bfloat\b", r" / ", r"\bmath\.", r"(?<![\w])round\("):
            assert not re.search(pattern, source), (method.__name__, pattern)

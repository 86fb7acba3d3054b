"""settle.scheme: the published explicit step with its step cap, beside the default semi-implicit one (issue 11).

The explicit step must rest where the uncapped published step bounces (a flat
landing, SPEC section 4), settle a whole bed, and converge to the
semi-implicit rest state as dt shrinks: both integrate the same overdamped
motion, so their rest poses differ by O(dt).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from packbed.errors import PipelineError
from packbed.kernels import settle as K

UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
TILTED = np.array([math.cos(0.2), math.sin(0.2), 0.0, 0.0])  # 0.4 rad off upright


def test_default_scheme_is_semi_implicit(small_run):
    run = small_run()
    assert run.pipeline.settle.scheme == "semi_implicit"
    assert not run.kind_elements[0].settings[0]["explicit"]
    assert small_run(settle={"scheme": "explicit"}).kind_elements[0].settings[0]["explicit"]


def test_unknown_scheme_is_one_clear_line(build):
    from conftest import SMALL, merged

    with pytest.raises(PipelineError) as info:
        build(merged(SMALL, settle={"scheme": "implicit"}))
    text = str(info.value)
    assert "settle.scheme" in text and "'semi_implicit', 'explicit'" in text and "'implicit'" in text
    assert "\n" not in text


def test_explicit_step_rests_a_flat_landing(small_run):
    """More than 2 / (dt C_F k) = 20 contacts: the uncapped explicit step bounces here (test_settle.py); capped it
    rests, at the semi-implicit rest height to within the rest band."""
    heights = {}
    for scheme in ("semi_implicit", "explicit"):
        run = small_run(settle={"step": "fixed", "scheme": scheme})
        centre, quat = np.array([0.3, -0.2, 0.9]), UPRIGHT.copy()
        record = run.settle(0, centre, quat)
        stage = record["stages"][0]
        assert record["status"] == K.STATUS_REST, scheme
        assert stage["contacts"] > 20
        assert stage["steps"] < 100
        heights[scheme] = centre[2]
    # rest band in height: |F| < eps / (C_F dt) = 0.01 of the weight, over n k = 145 * 100
    assert heights["explicit"] == pytest.approx(heights["semi_implicit"], abs=0.01 / (145 * 100.0))


def rest_pose(small_run, scheme: str, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A tilted cylinder tipping off a frozen one; eps scaled with dt keeps the force band of the rest test."""
    eps = 1e-2 * dt
    run = small_run(settle={"step": "fixed", "scheme": scheme, "time_step": dt, "eps_translation": eps,
                            "eps_rotation": eps})
    run.geometry.add(0, np.array([0.0, 0.0, 0.5]), UPRIGHT)
    centre, quat = np.array([0.35, 0.1, 2.2]), TILTED.copy()
    record = run.settle(0, centre, quat)
    assert record["status"] == K.STATUS_REST
    return centre, quat * np.sign(quat[0])


def test_explicit_converges_to_the_semi_implicit_rest_pose(small_run):
    gaps = []
    for dt in (1e-3, 2e-4):
        c_semi, q_semi = rest_pose(small_run, "semi_implicit", dt)
        c_expl, q_expl = rest_pose(small_run, "explicit", dt)
        assert abs(c_semi[2] - 1.5) < 0.01  # both came to rest on the frozen cylinder's top face
        gaps.append(max(np.abs(c_semi - c_expl).max(), np.abs(q_semi - q_expl).max()))
    assert gaps[1] < 1e-4
    assert gaps[1] < 0.5 * gaps[0]  # five times smaller dt: the gap shrinks with it (O(dt))


def test_explicit_scheme_fills_a_small_bed(small_run):
    run = small_run(settle={"scheme": "explicit"}, stop={"fill_height": None, "max_elements": 12})
    bed = run.fill()
    assert len(bed.centres) == 12
    assert np.count_nonzero(bed.status == K.STATUS_CAPPED) == 0
    assert bed.centres[:, 2].min() > 0.3  # on the base, not through it
    r = np.hypot(bed.centres[:, 0], bed.centres[:, 1])
    assert r.max() < 2.0


@pytest.mark.slow
def test_explicit_bed_porosity_agrees_within_the_seed_scatter(small_run):
    """Beds over 4 seeds (60 elements, Dc = 4): the two schemes' porosity below 2 Dp differ by less than three
    standard errors of the difference (about two minutes: the explicit step's cap holds the adaptive step
    near dt in contact)."""
    porosity = {}
    for scheme in ("semi_implicit", "explicit"):
        values = []
        for seed in (1, 2, 3, 4):
            run = small_run(seed=seed, settle={"scheme": scheme}, stop={"fill_height": None, "max_elements": 60})
            z = run.fill().centres[:, 2]
            values.append(1.0 - np.count_nonzero(z < 2.0) * (math.pi / 4) / (math.pi * 4.0 * 2.0))
        porosity[scheme] = np.array(values)
    a, b = porosity["semi_implicit"], porosity["explicit"]
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    assert se > 0
    assert abs(a.mean() - b.mean()) < 3 * se

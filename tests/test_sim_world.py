"""The world's motion: a heading bias turns the velocity and nothing else."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rulec
from rulec.sim.world import _rk4_biased

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("bias_deg", [0.0, 20.0, -35.0])
def test_a_heading_bias_rotates_the_path_of_a_straight_flight(bias_deg: float) -> None:
    core = rulec.load_monitor(ROOT / "rulesets" / "example1.rules").core
    P = core.param_row()[None]
    Q = np.zeros((1, 2))
    mode = np.array([0])  # Cruise: straight along +x at v
    plain = core.simulate(mode, Q, P, 20)
    bias = np.radians(bias_deg)
    turned = _rk4_biased(core, mode, Q, P, np.array([bias]), 1.0, 20, (0, 1))
    rot = np.array([[np.cos(bias), -np.sin(bias)], [np.sin(bias), np.cos(bias)]])
    np.testing.assert_allclose(turned[0], plain[0] @ rot.T, atol=1e-9)
    if bias_deg == 0.0:
        assert (turned == plain).all()

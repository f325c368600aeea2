"""The channel actuator disk (analysis/blockage.py) against its analytic limits."""

import math

import pytest
from scipy.optimize import minimize_scalar

from helix_cosim.analysis.blockage import channel_disk, unconfined_speed_ratio


@pytest.mark.parametrize("blockage", [0.01, 0.05, 0.1, 0.2])
def test_maximum_power_coefficient_is_garrett_and_cummins(blockage: float) -> None:
    """Garrett & Cummins (2007): in a channel of blockage B the largest C_P = C_T alpha
    (on the upstream speed) is 16/27 (1 - B)^-2, the Betz limit lifted by the confinement."""
    def minus_power(ct: float) -> float:
        try:
            return -ct * channel_disk(ct, blockage).disk
        except ValueError:  # more thrust than the disk can carry: no solution, no power
            return 0.0

    best = minimize_scalar(minus_power, bounds=(0.3, 2.5), method="bounded",
                           options={"xatol": 1e-8})
    assert -best.fun == pytest.approx(16.0 / 27.0 / (1.0 - blockage) ** 2, rel=1e-6)


@pytest.mark.parametrize("ct", [0.3, 0.75, 0.89])
def test_small_blockage_tends_to_unbounded_momentum_theory_and_glauert(ct: float) -> None:
    disk = channel_disk(ct, 1e-5)
    assert disk.disk == pytest.approx(0.5 * (1 + math.sqrt(1 - ct)), rel=1e-4)
    assert disk.wake == pytest.approx(math.sqrt(1 - ct), rel=1e-3)
    assert disk.unconfined_speed == pytest.approx(1.0, abs=1e-5)
    # Glauert's first-order tunnel correction U'/U = 1 + C_T B / (4 sqrt(1 - C_T))
    b = 0.001
    glauert = ct * b / (4 * math.sqrt(1 - ct))
    assert unconfined_speed_ratio(ct, b) - 1 == pytest.approx(glauert, rel=0.05)


def test_solution_conserves_mass_and_momentum() -> None:
    ct, b = 0.8, 0.026
    d = channel_disk(ct, b)
    core = b * d.disk / d.wake
    assert core * d.wake + (1 - core) * d.bypass == pytest.approx(1.0, rel=1e-12)
    assert d.bypass**2 - d.wake**2 == pytest.approx(ct, rel=1e-12)
    assert 0.5 * (d.bypass**2 - 1) - 0.5 * b * ct == pytest.approx(
        core * d.wake**2 + (1 - core) * d.bypass**2 - 1, abs=1e-12)
    # same thrust and disk speed in the unbounded stream U': C_T' = 4 a' (1 - a')
    a = 1 - d.disk / d.unconfined_speed
    assert 4 * a * (1 - a) * d.unconfined_speed**2 == pytest.approx(ct, rel=1e-12)
    assert 1.0 < d.unconfined_speed < 1.02 and d.disk > 0.5 * (1 + math.sqrt(1 - ct))


@pytest.mark.parametrize("ct, b, name", [(0.0, 0.02, "thrust_coefficient"),
                                         (3.5, 0.02, "thrust_coefficient"),
                                         (0.8, 0.0, "blockage"), (0.8, 0.6, "blockage"),
                                         (float("nan"), 0.02, "thrust_coefficient"),
                                         (2.5, 0.05, "more than a disk of blockage")])
def test_bad_arguments_are_named(ct: float, b: float, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        channel_disk(ct, b)

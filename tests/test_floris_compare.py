"""The FLORIS side-by-side (study.floris_compare): the turbine built from our data, the
greedy wake against an independent analytic deficit, FLORIS's helix term, the table column,
and the report without FLORIS."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from helix_cosim.study import floris_compare as fc
from helix_cosim.study.cases import ROW_SPACING_D
from helix_cosim.study.tables import FLORIS_HEADER, two_turbine_table, write_tables

pytest.importorskip("floris")

#: uniform inflow without shear: FLORIS's rotor-effective speed is the free stream
UNIFORM = fc.Inflow(9.0, 0.056, 0.0, "test")


def _single(speeds: np.ndarray):  # noqa: ANN202
    model = fc.floris_model(UNIFORM, n_turbines=1)
    n = speeds.size
    model.set(wind_speeds=speeds, wind_directions=np.full(n, 270.0),
              turbulence_intensities=np.full(n, 0.056))  # fmt: skip
    model.run()
    return model


def test_floris_turbine_reproduces_our_steady_curve() -> None:
    """Single turbine, no wake, uniform inflow: FLORIS's power and Ct at speeds between the
    table's nodes against our steady BEM solved afresh there. Tolerance 1 %: the table is
    interpolated linearly every 0.5 m/s, and for P ~ u^3 the midpoint error of linear
    interpolation is h^2 P'' / (8 P) = 0.75 (h / u)^2, 0.5 % at 6 m/s. Then the level against
    the DTU report."""
    speeds = np.array([6.25, 7.75, 8.94, 9.0, 10.25])
    model = _single(speeds)
    power = model.get_turbine_powers()[:, 0]
    ct = model.get_turbine_thrust_coefficients()[:, 0]
    for u, p, c in zip(speeds, power, ct, strict=True):
        p_ref, ct_ref = fc.steady_point(float(u))
        assert p == pytest.approx(p_ref, rel=0.01), u
        assert c == pytest.approx(ct_ref, rel=0.01), u

    # and independently of our BEM: FLORIS's power over the generator efficiency against the
    # aerodynamic power of the DTU report (data/dtu10mw/operating_curve.csv) in region 2,
    # within the 3 % our rigid rotor is expected to differ by (PROVENANCE.md)
    from helix_cosim.turbine.properties import load_operating_curve, load_turbine

    ref = load_operating_curve("dtu10mw")
    region2 = np.array([8.0, 9.0, 10.0])
    aero = _single(region2).get_turbine_powers()[:, 0] / load_turbine().generator_efficiency
    expect = np.interp(region2, ref["wind_speed_mps"], ref["power_kW_report"]) * 1e3
    np.testing.assert_allclose(aero, expect, rtol=0.03)


def _bastankhah_rotor_deficit(ct: float, x_d: float, ti: float) -> float:
    """Rotor-effective (cubic-mean over the disk) velocity deficit 1 - u/U of the
    Bastankhah & Porte-Agel (2014) Gaussian wake at x_d rotor diameters, on the axis of a
    turbine of the same diameter: C = 1 - sqrt(1 - Ct / (8 (sigma/D)^2)), sigma/D = k* x/D +
    0.2 sqrt(beta), beta = (1 + sqrt(1 - Ct)) / (2 sqrt(1 - Ct)), and the growth rate
    k* = 0.38 TI + 0.004 of Niayifar & Porte-Agel (2016)."""
    beta = 0.5 * (1.0 + math.sqrt(1.0 - ct)) / math.sqrt(1.0 - ct)
    sigma = (0.38 * ti + 0.004) * x_d + 0.2 * math.sqrt(beta)
    c = 1.0 - math.sqrt(1.0 - ct / (8.0 * sigma**2))
    r = np.linspace(0.0, 0.5, 401)[1:]  # disk of radius D/2, area weights 2 pi r dr
    u = 1.0 - c * np.exp(-(r**2) / (2.0 * sigma**2))
    return 1.0 - float(np.sum(u**3 * r) / np.sum(r)) ** (1.0 / 3.0)


def test_greedy_deficit_against_analytic_references() -> None:
    """Two turbines 5 D apart, greedy: T2's rotor-effective deficit in FLORIS has the right
    sign and size against the Bastankhah Gaussian deficit and the Jensen top-hat deficit
    (1 - sqrt(1 - Ct)) / (1 + 2 k x/D)^2 with the offshore k = 0.04, for FLORIS's own Ct of
    T1; a factor 1.5 either way (engineering models of the same wake differ by tens of per
    cent)."""
    model = fc.floris_model(UNIFORM)
    model.run()
    u = model.turbine_average_velocities[0]
    ct = float(model.get_turbine_thrust_coefficients()[0, 0])
    deficit = 1.0 - u[1] / u[0]
    gauss = _bastankhah_rotor_deficit(ct, ROW_SPACING_D, UNIFORM.turbulence_intensity)
    jensen = (1.0 - math.sqrt(1.0 - ct)) / (1.0 + 2 * 0.04 * ROW_SPACING_D) ** 2
    assert u[0] == pytest.approx(UNIFORM.wind_speed, rel=1e-6)
    assert 0.0 < deficit < 1.0
    for ref in (gauss, jensen):
        assert ref / 1.5 < deficit < 1.5 * ref, (deficit, gauss, jensen)


def test_helix_raises_t2_power_in_floris() -> None:
    """FLORIS's published helix behaviour: more wake mixing, so T2 gains, more at the larger
    amplitude, while the helix turbine loses power; CCW and CW are the same in FLORIS; DIC
    and the closed loop have no FLORIS model."""
    cmp = fc.compare_two_turbine(
        ("greedy", "ccw2.5", "cw2.5", "ccw4", "dic4", "ccw_cl", "sic2"), UNIFORM
    )
    r = cmp.rows
    assert r["greedy"]["power_T2_pct"] == 0.0
    assert 0.0 < r["ccw2.5"]["power_T2_pct"] < r["ccw4"]["power_T2_pct"]
    assert r["ccw4"]["power_T1_pct"] < r["ccw2.5"]["power_T1_pct"] < 0.0
    assert r["cw2.5"] == r["ccw2.5"]
    # derating: T1 loses what our steady BEM loses with the pitch offset, T2 gains
    p0, p2 = fc.steady_point(UNIFORM.wind_speed), fc.steady_point(
        UNIFORM.wind_speed, math.radians(2.0))
    assert r["sic2"]["power_T1_pct"] == pytest.approx(100 * (p2[0] / p0[0] - 1), abs=1e-6)
    assert r["sic2"]["power_T2_pct"] > 0.0
    assert set(cmp.missing) == {"dic4", "ccw_cl"}
    # each case starts from greedy operation: nothing of a previous case carries over
    model = fc.floris_model(UNIFORM)
    greedy = fc.case_powers(model, "greedy", UNIFORM)
    fc.case_powers(model, "ccw4", UNIFORM)
    fc.case_powers(model, "sic2", UNIFORM)
    np.testing.assert_allclose(fc.case_powers(model, "greedy", UNIFORM), greedy, rtol=1e-12)
    with pytest.raises(ValueError, match="allowed greedy"):
        fc.compare_two_turbine(("greedy", "helix9"), UNIFORM)


def _two_turbine_rows() -> list[dict]:
    from test_study_tables import _run

    runs = [_run("2T", case, 1.0 - 0.01 * i, t2_scale=1.0 + 0.02 * i)
            for i, case in enumerate(("greedy", "dic4", "ccw4"))]  # fmt: skip
    return two_turbine_table(runs)


def test_table_has_the_floris_column(tmp_path) -> None:  # noqa: ANN001
    tables = {"two_turbine": _two_turbine_rows()}
    lines = fc.floris_side_by_side(tables, [])  # no inflow planes: the study's targets
    md = write_tables(tables, tmp_path)["two_turbine"]
    header, _, *body = md.splitlines()
    cols = [c.strip() for c in header.strip("|").split("|")]
    assert cols.index(FLORIS_HEADER) == cols.index("power farm [%]") + 1
    cells = {row.split("|")[1].strip(): row.split("|")[cols.index(FLORIS_HEADER) + 1].strip()
             for row in body}  # fmt: skip
    assert cells["greedy"] == "+0.0 / +0.0 / +0.0"
    assert cells["dic4"] == "n/a"
    t1, t2, farm = (float(x) for x in cells["ccw4"].split(" / "))
    assert t1 < 0.0 < t2
    with (tmp_path / "two_turbine.csv").open() as f:
        rows = {r["case"]: r for r in csv.DictReader(f)}
    assert float(rows["ccw4"]["floris_power_T2_pct"]) == pytest.approx(t2, abs=0.05)
    assert math.isnan(float(rows["dic4"]["floris_power_T2_pct"]))
    text = "\n".join(lines)
    assert "FLORIS " + str(fc.floris_version()) in text
    assert "study's targets" in text and "n/a (dic4)" in text
    les = next(r for r in tables["two_turbine"] if r["case"] == "greedy")
    assert f"in the LES: T1 {les['power_T1_MW']:.2f} MW" in text


def test_without_floris_the_report_says_so(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(fc, "floris_version", lambda: None)
    tables = {"two_turbine": _two_turbine_rows()}
    lines = fc.floris_side_by_side(tables, [])
    assert len(lines) == 1 and "not installed" in lines[0]
    md = write_tables(tables, tmp_path)["two_turbine"]
    assert "FLORIS" not in md
    assert "floris" not in (tmp_path / "two_turbine.csv").read_text()

"""FlowConfig / Grid validation: unknown keys and bad values name the parameter."""

import numpy as np
import pytest

from helix_cosim.flow.config import FlowConfig
from helix_cosim.flow.grid import Grid, is_fft_friendly, max_neighbour_ratio


def test_defaults_follow_design_guidance() -> None:
    cfg = FlowConfig()
    g = cfg.grid
    d = 178.3
    assert 18.0 <= g.dx <= 22.0 and g.dx == g.dy == g.dz
    assert 16 <= g.lx / d <= 20 and 6 <= g.ly / d <= 7.5 and 4 <= g.lz / d <= 5
    assert is_fft_friendly(g.nx) and is_fft_friendly(g.ny)
    assert cfg.ground_kind == "free_slip"
    assert FlowConfig(inflow="turbulent").ground_kind == "wall"


def test_from_dict_nested() -> None:
    cfg = FlowConfig.from_dict(
        {
            "grid": {"nx": 64, "ny": 32, "nz": 20},
            "turbines": [{"x": 500.0, "y": 320.0}],
            "probes": [{"turbine": 0, "distance": 3.0}],
            "fringe": {"length": 200.0},
            "output": {"snapshot_interval": 10.0},
        }
    )
    assert cfg.grid.nx == 64 and cfg.turbines[0].n_radial == 16
    assert cfg.effective_probes[0].label == "T1_probe_3D"
    assert cfg.effective_kernel_width == pytest.approx(40.0)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"windspeed": 9.0}, "unknown flow config key 'windspeed'; allowed keys: grid, inflow"),
        ({"grid": {"nx": 64, "nq": 3}}, "unknown grid key 'nq'"),
        ({"turbines": [{"x": 1.0, "y": 2.0, "hub": 3}]}, "unknown turbine key 'hub'"),
        ({"turbines": [{"x": 1.0}]}, "turbine needs key 'y'"),
        ({"fringe": {"width": 3}}, "unknown fringe key 'width'"),
        ({"output": {"dir": "x"}}, "unknown output key 'dir'"),
        ({"inflow": "mann"}, "inflow must be one of"),
        ({"precision": "half"}, "precision must be one of"),
        ({"dt": -1.0}, "dt must be > 0"),
        ({"ti": 0.7}, "ti must be in"),
        ({"z0": 15.0}, "z0 must be below"),
        ({"grid": {"nx": 62}}, "grid.nx = 62"),
        ({"grid": {"dz": 0.0}}, "grid.dz must be a positive"),
        ({"fringe": {"strength": 5.0}}, "fringe.strength \\* dt"),
        ({"probes": [{"turbine": 1}]}, "probe turbine index 1"),
    ],
)
def test_bad_input_names_the_key(data: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FlowConfig.from_dict(data)


def test_grid_coordinates() -> None:
    g = Grid(8, 6, 4, 2.0, 3.0, 5.0)
    assert g.x_faces[1] == 2.0 and g.x_centres[0] == 1.0
    assert g.z_faces[-1] == g.lz == 20.0 and g.shape_w == (8, 6, 5)
    assert g.filter_width == pytest.approx(30.0 ** (1 / 3))


ROTOR = {"x": 535.0, "y": 600.0}


def test_wake_grid_resolves_the_rotor_tube_and_stretches_outside() -> None:
    cfg = FlowConfig.from_dict({"grid": {"cell": 10.0}, "turbines": [ROTOR],
                                "kernel_width": 15.0})  # fmt: skip
    g = cfg.grid
    assert (g.lx, g.ly, g.lz) == pytest.approx((3200.0, 1200.0, 800.0))
    assert g.dx == 10.0 and not g.uniform
    # the uniform core holds the rotor-swept tube plus the margin, in y and from the ground
    r = 89.15 + 89.15
    core_y = (g.y_centres > 600.0 - r) & (g.y_centres < 600.0 + r)
    core_z = g.z_centres < 119.0 + r
    assert np.allclose(g.dy_cells[core_y], 10.0) and np.allclose(g.dz_cells[core_z], 10.0)
    # outside: growth by at most the stretch ratio, up to the largest cell
    assert max_neighbour_ratio(g.dy_cells, True) <= 1.06 + 1e-9
    assert max_neighbour_ratio(g.dz_cells, False) <= 1.06 + 1e-9
    assert g.dy_cells.max() <= 20.0 * 1.1 and g.dz_cells.max() <= 20.0 * 1.1
    # far fewer cells than a uniform 10 m grid of the same domain
    assert g.n_cells < 0.55 * (320 * 120 * 80)


def test_wake_grid_core_follows_two_rotors() -> None:
    turbines = [ROTOR, {"x": 1426.5, "y": 500.0}]
    g = FlowConfig.from_dict({"grid": {"cell": 16.0}, "turbines": turbines}).grid
    fine = g.y_centres[np.isclose(g.dy_cells, 16.0)]
    assert fine.min() < 500.0 - 2 * 89.15 and fine.max() > 600.0 + 2 * 89.15


@pytest.mark.parametrize(
    ("grid", "extra", "match"),
    [
        ({"cell": 10.0, "stretch_ratio": 1.2}, {}, "grid.stretch_ratio must be in \\(1, 1.1\\]"),
        ({"cell": 10.0, "max_cell": 5.0}, {}, "grid.max_cell = 5.0 m must be >= grid.cell"),
        ({"cell": -1.0}, {}, "grid.cell must be a positive length"),
        ({"cell": 10.0, "nx": 40}, {}, "unknown grid key 'nx' of a stretched grid"),
        ({"cell": 10.0, "ly": 300.0}, {}, "outside the domain width"),
        ({"cell": 10.0, "lz": 250.0}, {}, "above the domain height"),
        ({"cell": 20.0}, {"kernel_width": 15.0}, "kernel_width = 15 m is narrower than 1 cell"),
    ],
)
def test_wake_grid_bad_input_names_the_key(grid: dict, extra: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FlowConfig.from_dict({"grid": grid, "turbines": [ROTOR], **extra})


def test_wake_grid_needs_a_turbine_and_grids_refuse_sharp_stretching() -> None:
    with pytest.raises(ValueError, match="needs at least one turbine"):
        FlowConfig.from_dict({"grid": {"cell": 10.0}})
    edges = (0.0, 10.0, 20.0, 40.0, 60.0)  # 10 m next to 20 m: ratio 2
    with pytest.raises(ValueError, match="grid.z_edges: neighbouring cells differ by a factor 2"):
        Grid(8, 8, 4, 10.0, 10.0, 10.0, z_edges=edges)
    with pytest.raises(ValueError, match="grid.y_edges must increase"):
        Grid(8, 4, 4, 10.0, 10.0, 10.0, y_edges=(0.0, 10.0, 10.0, 20.0, 30.0))

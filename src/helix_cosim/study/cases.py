"""The helix study's cases and settings, and the scenario dict of each run.

The nine control cases of docs/method.md (section 7, after Frederik et al. 2020) and the
closed-loop helix ``ccw_cl`` (docs/control.md) run on two layouts (one turbine; two turbines
5 D apart, only the upstream one excited) in turbulent inflow (Case II). Case I (uniform
laminar inflow) runs a few helix cases for the mechanism figures, and a Strouhal sweep (DIC
by default; helix cases too, if asked) runs on the single-turbine layout. Every run is one
:class:`RunSpec`; its scenario dict follows the schema of
:func:`helix_cosim.cosim.scenario.scenario_from_dict`.

Units: SI, except ``*_deg`` keys (degrees), as in scenario files.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from helix_cosim.resolution import DEFAULT_WAKE_CELL, LES_DT_PER_CELL, WAKE_KERNEL_CELLS
from helix_cosim.turbine.data import turbine_scalar

#: DTU 10 MW rotor diameter [m] and hub height [m] (data/dtu10mw/turbine.toml; Bak et al. 2013)
ROTOR_DIAMETER = turbine_scalar("rotor_diameter")
HUB_HEIGHT = turbine_scalar("hub_height")
#: hub-height wind speed of Cases I and II [m/s] and Case II turbulence intensity [-]
WIND_SPEED = 9.0
TURBULENCE_INTENSITY = 0.05
#: first rotor 3 D behind the inflow plane (docs/flow.md "Suggested layout"); rows 5 D apart
FIRST_ROTOR_X_D = 3.0
ROW_SPACING_D = 5.0
#: the Strouhal number of the nine cases (docs/method.md section 5; St 0.25 as in Frederik
#: et al. 2020)
BASELINE_STROUHAL = 0.25

#: the control cases: case name -> (controller strategy, controller parameters). The nine of
#: the method, then ccw_cl: the closed-loop helix (CCW) whose tilt/yaw moments track the
#: amplitude that the open-loop ccw4 realises in uniform 9 m/s (4.33 MN m MBC, the strategy's
#: default; docs/control.md). New cases go at the end: the scenario dicts of the others, and
#: so their run identities, do not change.
CONTROL_CASES: dict[str, tuple[str, dict[str, float]]] = {
    "greedy": ("greedy", {}),
    "sic1": ("sic", {"pitch_offset_deg": 1.0}),
    "sic2": ("sic", {"pitch_offset_deg": 2.0}),
    "dic2.5": ("dic", {"amplitude_deg": 2.5}),
    "ccw2.5": ("helix_ccw", {"amplitude_deg": 2.5}),
    "cw2.5": ("helix_cw", {"amplitude_deg": 2.5}),
    "dic4": ("dic", {"amplitude_deg": 4.0}),
    "ccw4": ("helix_ccw", {"amplitude_deg": 4.0}),
    "cw4": ("helix_cw", {"amplitude_deg": 4.0}),
    "ccw_cl": ("helix_closed_loop", {}),
}
CASE_NAMES = tuple(CONTROL_CASES)
BASELINE_CASE = "greedy"
#: strategies with an excitation frequency (they take strouhal, reference_wind_speed, ...)
DYNAMIC_STRATEGIES = ("dic", "helix_ccw", "helix_cw", "helix_closed_loop")
#: the cases with an excitation frequency (DIC and helix)
DYNAMIC_CASES = tuple(
    c for c, (strategy, _) in CONTROL_CASES.items() if strategy in DYNAMIC_STRATEGIES
)

#: the sweep's strategies (``helix-cosim sweep --strategies``) -> controller strategy
SWEEP_STRATEGIES = {"ccw": "helix_ccw", "cw": "helix_cw", "dic": "dic"}
#: allowed sweep amplitudes (0, max] [deg]: at 10 deg and St 0.5 the helix's blade pitch
#: (f_r + f_e, about 0.16 Hz at 9 m/s) moves at about 10 deg/s, the DTU 10 MW
#: actuator's rate limit
SWEEP_MAX_AMPLITUDE_DEG = 10.0
_SWEEP_CASE = re.compile(r"(ccw|cw|dic)(\d+(?:\.\d+)?)")


def sweep_case_name(strategy: str, amplitude_deg: float) -> str:
    """The case name of a sweep point, e.g. ``ccw3`` or ``dic2.5``: a case of
    :data:`CONTROL_CASES` where one has that strategy and amplitude (``ccw4``), so a sweep
    point and the study's run of that case are one run."""
    if strategy not in SWEEP_STRATEGIES:
        raise ValueError(f"strategy {strategy!r}: allowed {', '.join(SWEEP_STRATEGIES)}")
    return f"{strategy}{float(amplitude_deg):g}"


def control_case(name: str) -> tuple[str, dict[str, float]]:
    """Controller strategy and parameters of a case: one of :data:`CONTROL_CASES`, or a sweep
    case ``<ccw|cw|dic><amplitude in deg>`` (:func:`sweep_case_name`)."""
    if name in CONTROL_CASES:
        return CONTROL_CASES[name]
    m = _SWEEP_CASE.fullmatch(name)
    if m is None:
        raise ValueError(f"case {name!r}: allowed {', '.join(CASE_NAMES)} or a sweep case "
                         f"<{'|'.join(SWEEP_STRATEGIES)}><amplitude deg>")  # fmt: skip
    return SWEEP_STRATEGIES[m.group(1)], {"amplitude_deg": float(m.group(2))}


#: grids by resolution name: cells and spacing [m]. "default" is the flow unit's default
#: (20 m = D/8.9, 3.2 x 1.2 x 0.8 km, docs/flow.md); "medium" 30 m = D/5.9 on about the same
#: domain (3.24 x 1.2 x 0.81 km; 0.3 x the cells of default); "coarse" doubles the default
#: spacing (quick looks, D/4.5); "tiny" is for tests only (60 m cells, the rotor spans three).
RESOLUTIONS: dict[str, dict[str, float]] = {
    "default": {"nx": 160, "ny": 60, "nz": 40, "dx": 20.0, "dy": 20.0, "dz": 20.0},
    "medium": {"nx": 108, "ny": 40, "nz": 27, "dx": 30.0, "dy": 30.0, "dz": 30.0},
    "coarse": {"nx": 80, "ny": 30, "nz": 20, "dx": 40.0, "dy": 40.0, "dz": 40.0},
    "tiny": {"nx": 40, "ny": 16, "nz": 12, "dx": 60.0, "dy": 60.0, "dz": 60.0},
}

#: the convergence ladder (docs/convergence.md): stretched wake grids (flow.grid.WakeGridSpec)
#: on the default domain, the rotor/wake cell and the projection width refined together at
#: kernel = KERNEL_CELLS_LADDER cells; the LES step keeps the default's CFL (dt = 0.04 s/m x
#: cell, split from the 0.8 s exchange). Key: "wake<cell>".
KERNEL_CELLS_LADDER = WAKE_KERNEL_CELLS
LADDER_CELLS = (20.0, 16.0, 12.5, 10.0, 8.0)


def ladder_resolution(cell: float, kernel_cells: float = KERNEL_CELLS_LADDER) -> dict[str, float]:
    """Flow parameters of a ladder level: wake cell [m], kernel width [m], LES dt [s]."""
    return {"wake_cell": cell, "kernel_width": kernel_cells * cell,
            "les_dt": LES_DT_PER_CELL * cell}  # fmt: skip


RESOLUTIONS.update({f"wake{c:g}": ladder_resolution(c) for c in LADDER_CELLS})
#: Default domain width of a stretched grid [m] (flow.grid.WakeGridSpec.ly)
WAKE_DOMAIN_WIDTH = 1200.0


def domain_width(grid: dict[str, float]) -> float:
    """Width of the domain [m] of a RESOLUTIONS entry (turbines sit at its centre)."""
    if "ny" in grid:
        return float(grid["ny"] * grid["dy"])
    return float(grid.get("domain_width", WAKE_DOMAIN_WIDTH))


def describe_resolution(grid: dict[str, float]) -> str:
    """One line of text for a RESOLUTIONS entry (cells, spacing, domain)."""
    if "ny" in grid:
        return (
            f"{grid['nx']:.0f} x {grid['ny']:.0f} x {grid['nz']:.0f} cells of {grid['dx']:g} x "
            f"{grid['dy']:g} x {grid['dz']:g} m ({grid['nx'] * grid['dx'] / 1000:g} x "
            f"{grid['ny'] * grid['dy'] / 1000:g} x {grid['nz'] * grid['dz'] / 1000:g} km)"
        )
    kernel = grid.get("kernel_width")
    return (
        f"stretched wake grid: {grid['wake_cell']:g} m cells in x and in the rotor/wake core "
        f"(flow.grid.WakeGridSpec), kernel width {kernel:g} m, LES step "
        f"{grid.get('les_dt', 0.8):g} s"
    )
#: flow sets: Case II (turbulent, all performance numbers), Case I (uniform, mechanism)
FLOW_SETS = ("caseII", "caseI")
#: Case II layouts: name -> turbines in a row, ROW_SPACING_D apart ("row3": a row of three)
LAYOUTS = {"1T": 1, "2T": 2, "row3": 3}
#: wake behind the last turbine of a row before the outlet fringe [rotor diameters]
ROW_WAKE_D = 7.0


def row_domain_length(n_turbines: int, cell: float) -> float | None:
    """Domain length [m] a row of ``n_turbines`` needs on a wake grid of ``cell`` (ROW_WAKE_D
    of wake behind the last one, then the flow model's outlet fringe), rounded up to an
    FFT-friendly number of cells; None for one or two turbines, which fit the default
    3.2 km."""
    if n_turbines <= 2:
        return None
    # the flow package loads the LES kernels: imported only for a row of three or more
    from helix_cosim.flow.fringe import FringeSettings
    from helix_cosim.flow.grid import is_fft_friendly

    need = ((FIRST_ROTOR_X_D + ROW_SPACING_D * (n_turbines - 1) + ROW_WAKE_D) * ROTOR_DIAMETER
            + FringeSettings().length)  # fmt: skip
    nx = math.ceil(need / cell - 1e-9)
    while not is_fft_friendly(nx):
        nx += 1
    return nx * cell


def excitation_period(
    strouhal: float = BASELINE_STROUHAL,
    wind_speed: float = WIND_SPEED,
    diameter: float = ROTOR_DIAMETER,
) -> float:
    """Excitation period 1 / f_e = D / (St U) [s] (79.2 s at St 0.25, 9 m/s)."""
    if strouhal <= 0.0:
        raise ValueError(f"strouhal must be > 0, got {strouhal}")
    return diameter / (strouhal * wind_speed)


@dataclass(frozen=True)
class StudySettings:
    """What every run of the study shares.

    Attributes:
        resolution: a key of :data:`RESOLUTIONS`.
        spin_up: simulated time excluded from every statistic and from the flow means [s].
        averaging: simulated time after the spin-up that the statistics cover [s]; at least
            ten excitation periods at St 0.25 (792 s) for a study run.
        seeds: Mann-box seeds of the turbulent inflow; every case runs on every seed, all
            cases of one seed see the same inflow.
        base_step: macro step of the turbines and controllers [s] (0.2 s: about 40 steps per
            rotor revolution of ~7.5 s).
        flow_rate: the flow unit communicates every flow_rate base steps (0.8 s = its dt).
        record_interval: sampling interval of the time series [s].
        case1_spin_up, case1_periods: Case I: spin-up [s] and excitation periods after it.
        case1_cases: Case I control cases (mechanism figures).
        layouts: the Case II layouts (keys of :data:`LAYOUTS`; "row3" adds a row of three
            with its own farm table).
        snapshots_per_period: Case I plane snapshots per excitation period.
        strouhal_sweep: extra Strouhal numbers on the single-turbine layout (the sweep also
            uses the St 0.25 runs of the nine cases).
        sweep_cases: the control cases (strategy and amplitude) whose excitation frequency
            the sweep varies (the method's sweep is DIC, docs/method.md section 7; a helix
            case answers the open question of the helix's best frequency).
    """

    resolution: str = f"wake{DEFAULT_WAKE_CELL:g}"
    spin_up: float = 240.0
    averaging: float = 800.0
    seeds: tuple[int, ...] = (1,)
    base_step: float = 0.2
    flow_rate: int = 4
    record_interval: float = 0.4
    case1_spin_up: float = 240.0
    case1_periods: float = 2.0
    case1_cases: tuple[str, ...] = ("ccw4", "cw4")
    layouts: tuple[str, ...] = ("1T", "2T")
    snapshots_per_period: int = 16
    strouhal_sweep: tuple[float, ...] = (0.15, 0.35, 0.5)
    sweep_cases: tuple[str, ...] = ("dic4",)

    def __post_init__(self) -> None:
        # one type per field: the run identities are hashed from JSON, where 200 and 200.0
        # differ (a study built in Python must find the records the command line wrote)
        for key in ("spin_up", "averaging", "base_step", "record_interval", "case1_spin_up",
                    "case1_periods"):  # fmt: skip
            object.__setattr__(self, key, float(getattr(self, key)))
        object.__setattr__(self, "strouhal_sweep", tuple(float(x) for x in self.strouhal_sweep))
        if self.resolution not in RESOLUTIONS:
            raise ValueError(f"resolution {self.resolution!r}: allowed {', '.join(RESOLUTIONS)}")
        for key in ("spin_up", "case1_spin_up"):
            if getattr(self, key) < 0.0:
                raise ValueError(f"{key} must be >= 0 s, got {getattr(self, key)}")
        for key in ("averaging", "base_step", "record_interval", "case1_periods"):
            if getattr(self, key) <= 0.0:
                raise ValueError(f"{key} must be > 0, got {getattr(self, key)}")
        if not self.seeds or any(int(s) != s or s < 0 for s in self.seeds):
            raise ValueError(f"seeds must be non-negative integers, got {self.seeds}")
        if self.flow_rate < 1:
            raise ValueError(f"flow_rate must be an integer >= 1, got {self.flow_rate}")
        for c in (*self.case1_cases, *self.sweep_cases):
            if c not in CONTROL_CASES:
                raise ValueError(f"case {c!r}: allowed {', '.join(CASE_NAMES)}")
        for layout in self.layouts:
            if layout not in LAYOUTS:
                raise ValueError(f"layout {layout!r}: allowed {', '.join(LAYOUTS)}")
        if not self.sweep_cases:
            raise ValueError(f"sweep_cases is empty: allowed {', '.join(DYNAMIC_CASES)}")
        for c in self.sweep_cases:
            if c not in DYNAMIC_CASES:
                raise ValueError(
                    f"sweep case {c!r} has no excitation frequency: allowed "
                    f"{', '.join(DYNAMIC_CASES)}"
                )
        if any(st <= 0.0 for st in self.strouhal_sweep):
            raise ValueError(f"strouhal_sweep values must be > 0, got {self.strouhal_sweep}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudySettings:
        data = dict(data)
        if "sweep_case" in data:  # study.json of an earlier version: one sweep case
            data["sweep_cases"] = [data.pop("sweep_case")]
        for key in ("seeds", "case1_cases", "strouhal_sweep", "sweep_cases", "layouts"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)


@dataclass(frozen=True)
class RunSpec:
    """One simulation of the study.

    Attributes:
        flow_set: "caseII" (turbulent) or "caseI" (uniform laminar).
        layout: a key of :data:`LAYOUTS` ("1T", "2T", "row3").
        case: a key of :data:`CONTROL_CASES`.
        seed: inflow seed (Case II; Case I is deterministic and uses seed 0).
        strouhal: excitation Strouhal number (dynamic strategies).
        spin_up, stop_time: [s].
        snapshot_interval: plane snapshots every [s] (0: none).
        settings: the shared settings (grid, steps).
        warm_start: fork from the greedy spin-up of its inflow and layout at
            :attr:`fork_time` (study/warm_start.py) instead of starting cold at t = 0.
    """

    flow_set: str
    layout: str
    case: str
    seed: int
    strouhal: float
    spin_up: float
    stop_time: float
    snapshot_interval: float
    settings: StudySettings = field(repr=False)
    warm_start: bool = False

    @property
    def fork_time(self) -> float:
        """Where a warm-started run forks from its spin-up [s]: the spin-up rounded down to
        a step where every unit communicates (a multiple of base_step x flow_rate)."""
        exchange = self.settings.base_step * self.settings.flow_rate
        return math.floor(self.spin_up / exchange + 1e-9) * exchange

    @property
    def run_id(self) -> str:
        """Folder name, e.g. ``caseII_1T_s1_dic2.5`` or ``caseII_1T_s1_dic4_St0.35``."""
        st = ""
        strategy = control_case(self.case)[0]
        if strategy in DYNAMIC_STRATEGIES and not math.isclose(self.strouhal, BASELINE_STROUHAL):
            st = f"_St{self.strouhal:g}"
        return f"{self.flow_set}_{self.layout}_s{self.seed}_{self.case}{st}"

    @property
    def n_turbines(self) -> int:
        return LAYOUTS[self.layout]

    def identity(self) -> dict[str, Any]:
        """Everything that defines the run's result (hashed for resumability). The warm
        start enters only when enabled: a cold run keeps the identity (and the hash of its
        committed record) it had before warm starts existed."""
        ident = {
            "flow_set": self.flow_set,
            "layout": self.layout,
            "case": self.case,
            "seed": self.seed,
            "strouhal": self.strouhal,
            "spin_up": self.spin_up,
            "stop_time": self.stop_time,
            "snapshot_interval": self.snapshot_interval,
            "resolution": self.settings.resolution,
            "grid": RESOLUTIONS[self.settings.resolution],
            "base_step": self.settings.base_step,
            "flow_rate": self.settings.flow_rate,
            "record_interval": self.settings.record_interval,
        }
        if self.warm_start:  # the case's controller starts at the fork, after a greedy spin-up
            ident["warm_start"] = {"fork_time": self.fork_time, "spin_up_case": BASELINE_CASE}
        return ident

    def scenario_identity(self) -> dict[str, Any]:
        """The run's full scenario dict without the FMU folder (where the FMUs lie changes
        nothing; what they are enters the study's run identity by their digest)."""
        scenario = self.scenario_dict(Path("."))
        del scenario["simulation"]["fmu_dir"]
        return scenario

    def config_hash(self) -> str:
        """SHA-256 (16 hex digits) of the identity and the full scenario."""
        text = json.dumps({**self.identity(), "scenario": self.scenario_identity()},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def scenario_dict(self, fmu_dir: Path) -> dict[str, Any]:
        """The scenario (schema of ``scenario_from_dict``) of this run."""
        s = self.settings
        grid = dict(RESOLUTIONS[s.resolution])
        ly = domain_width(grid)
        strategy, params = control_case(self.case)
        ctrl = dict(params)
        if strategy in DYNAMIC_STRATEGIES:
            ctrl.update(
                strouhal=self.strouhal,
                reference_wind_speed=WIND_SPEED,
                rotor_diameter=ROTOR_DIAMETER,
            )
        turbines = []
        for i in range(self.n_turbines):
            x = (FIRST_ROTOR_X_D + ROW_SPACING_D * i) * ROTOR_DIAMETER
            turbine: dict[str, Any] = {
                "name": f"T{i + 1}",
                "strategy": strategy if i == 0 else "greedy",
                "position": [x, 0.5 * ly, HUB_HEIGHT],
            }
            if i == 0 and ctrl:
                turbine["controller_parameters"] = ctrl
            turbines.append(turbine)
        flow_params: dict[str, Any] = {
            **grid,
            "spin_up": self.spin_up,
            "snapshot_interval": self.snapshot_interval,
        }
        if self.flow_set == "caseII":
            flow_params.update(ti=TURBULENCE_INTENSITY, seed=float(self.seed))
        if "wake_cell" in grid:  # only a row of three or more changes the domain
            length = row_domain_length(self.n_turbines, float(grid["wake_cell"]))
            if length is not None:
                flow_params["domain_length"] = length
        return {
            "scenario": {
                "name": self.run_id,
                "description": f"helix study {self.flow_set} {self.layout} "
                f"{self.case} St {self.strouhal:g} seed {self.seed}",
            },
            "simulation": {
                "stop_time": self.stop_time,
                "base_step": s.base_step,
                "record_interval": s.record_interval,
                "fmu_dir": str(fmu_dir),
                "progress": False,
            },
            "wind": {"speed": WIND_SPEED},
            "flow": {
                "inflow": "turbulent" if self.flow_set == "caseII" else "uniform",
                "rate": s.flow_rate,
                "parameters": flow_params,
            },
            "turbines": turbines,
        }


def _round_to_step(t: float, step: float) -> float:
    """``t`` rounded up to a multiple of ``step`` (stop times must be multiples of H)."""
    return math.ceil(t / step - 1e-9) * step


def study_runs(
    settings: StudySettings,
    cases: tuple[str, ...] | None = None,
    sets: tuple[str, ...] = ("caseII", "caseI", "sweep"),
    warm_start: bool = False,
) -> list[RunSpec]:
    """Every run of the study: the ten cases (two-turbine runs first), Case I, the sweep.

    Args:
        settings: shared settings.
        cases: subset of :data:`CASE_NAMES` for Case II (None: all ten; the baseline is
            always added because every number is relative to it).
        sets: which groups to include: "caseII" (ten cases x two layouts x seeds), "caseI"
            (mechanism), "sweep" (Strouhal sweep of ``settings.sweep_cases``, single
            turbine, first seed).
        warm_start: the Case II and sweep runs fork from one greedy spin-up per seed and
            layout (study/warm_start.py); Case I (plane snapshots, which a fork cannot
            continue) always starts cold.
    """
    for s in sets:
        if s not in ("caseII", "caseI", "sweep"):
            raise ValueError(f"sets: {s!r} is not one of caseII, caseI, sweep")
    chosen = list(CASE_NAMES if cases is None else cases)
    for c in chosen:
        if c not in CONTROL_CASES:
            raise ValueError(f"case {c!r}: allowed {', '.join(CASE_NAMES)}")
    if BASELINE_CASE not in chosen:
        chosen.insert(0, BASELINE_CASE)
    h = settings.base_step
    stop2 = _round_to_step(settings.spin_up + settings.averaging, h)
    runs: list[RunSpec] = []
    if "caseII" in sets:
        for layout in sorted(settings.layouts, key=lambda lay: -LAYOUTS[lay]):
            for seed in settings.seeds:
                runs += [
                    RunSpec(
                        "caseII",
                        layout,
                        c,
                        int(seed),
                        BASELINE_STROUHAL,
                        settings.spin_up,
                        stop2,
                        0.0,
                        settings,
                    )
                    for c in chosen
                ]
    if "sweep" in sets:
        seed = int(settings.seeds[0])
        runs += [
            RunSpec(
                "caseII",
                "1T",
                case,
                seed,
                float(st),
                settings.spin_up,
                stop2,
                0.0,
                settings,
            )
            for case in settings.sweep_cases
            for st in settings.strouhal_sweep
            if not math.isclose(st, BASELINE_STROUHAL)
        ]
    if "caseI" in sets:
        period = excitation_period()
        stop1 = _round_to_step(settings.case1_spin_up + settings.case1_periods * period, h)
        snap = period / settings.snapshots_per_period
        runs += [
            RunSpec(
                "caseI",
                "1T",
                c,
                0,
                BASELINE_STROUHAL,
                settings.case1_spin_up,
                stop1,
                snap,
                settings,
            )
            for c in settings.case1_cases
        ]

    # the nine cases of the first seed first (two turbines, the longer runs, before one),
    # then Case I, the sweep, and the nine cases of the other seeds: a study stopped part way
    # (a session's end) has complete tables of one inflow before it adds a second
    first_seed = int(settings.seeds[0])

    def order(r: RunSpec) -> tuple[int, float]:
        nine = r.flow_set == "caseII" and math.isclose(r.strouhal, BASELINE_STROUHAL)
        if nine:
            group = 0 if r.seed == first_seed else 3
        else:
            group = 1 if r.flow_set == "caseI" else 2
        return group, -r.stop_time * (1.0 + 0.3 * (LAYOUTS[r.layout] - 1))

    runs.sort(key=order)
    if warm_start:
        runs = [replace(r, warm_start=True) if r.snapshot_interval == 0.0 else r for r in runs]
    return runs

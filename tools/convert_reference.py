"""One-off conversion of the DTU 10 MW reference tables into the package's own CSV format.

A developer tool, not part of the runtime package (neither ``helix_cosim`` nor the FMUs import
it): its output is committed as package data in ``src/helix_cosim/data/dtu10mw``, and the
package never reads the input tables. Run from the repository root:

    python tools/convert_reference.py REF_DIR src/helix_cosim/data/dtu10mw [BLADE_AXIS]

``REF_DIR`` holds the collected public tables, each already reduced to CSV: ``blade.csv``
(SOWFA planform: ``radius_m, chord_m, twist_deg, rel_thickness, airfoil_name``),
``polar_<name>.csv`` (``alpha_deg, cl, cd``) for the names in :data:`POLAR_NAMES`, and
``operating_curve.csv``; ``BLADE_AXIS`` is the DTU HAWC2 model's
``DTU_10MW_RWT_blade_axis_prebend.dat``. Where each of them comes from (repository, path,
commit) is in ``src/helix_cosim/data/dtu10mw/PROVENANCE.md``.

What it does (see data/dtu10mw/PROVENANCE.md): every polar keeps its three columns with numbers
re-printed as plain decimals; operating_curve.csv is copied with its columns unchanged.
blade.csv comes from the DTU HAWC2 model's blade axis file when it is given
(:func:`convert_hawc2_blade`), otherwise from the SOWFA planform of the reference folder
(:func:`convert_sowfa_blade`, kept for comparison only: its chord and twist sit 2.8 m inboard
of the DTU blade's, see PROVENANCE.md). ``turbine.toml`` is written by hand (it carries notes).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

POLAR_NAMES = ("Cylinder", "FFA_W3_600", "FFA_W3_480", "FFA_W3_360", "FFA_W3_301", "FFA_W3_241")
#: relative thickness [-] of each airfoil (from its name; the cylinder is 1.0)
POLAR_THICKNESS = {"Cylinder": 1.0, "FFA_W3_600": 0.600, "FFA_W3_480": 0.480,
                   "FFA_W3_360": 0.360, "FFA_W3_301": 0.301, "FFA_W3_241": 0.241}  # fmt: skip
BLADE_HEADER = ["radius_m", "chord_m", "twist_deg", "rel_thickness", "airfoil"]


def _fmt(token: str) -> str:
    """Re-print a number token as a plain decimal (the source mixes 1.8E+02 and 180 styles)."""
    return repr(float(token)) if "e" in token.lower() else token


def nearest_airfoil(rel_thickness: float) -> str:
    """Name of the airfoil whose relative thickness [-] is nearest (informational column)."""
    return min(POLAR_THICKNESS, key=lambda name: abs(POLAR_THICKNESS[name] - rel_thickness))


def hawc2_blade_rows(axis_text: str) -> list[list[str]]:
    """blade.csv rows from a HAWC2 blade axis table (DTU_10MW_RWT_blade_axis_prebend.dat).

    Columns of the source: axis_x, axis_y, axis_z [m], rot_x, rot_y, rot_z [deg], chord [m],
    rthick [%], x_c_pitch, y_c_pitch. axis_z runs from the blade root at the hub radius
    (2.8 m) to the tip (89.166 m), i.e. it is the radius from the rotor centre; HAWC2's twist
    is rot_z with the opposite sign of ours (rot_z = -14.5 deg at the root, where our
    alpha = phi - twist - pitch needs +14.5 deg). Prebend (axis_x, axis_y) and the pitch-axis
    offsets are dropped: the model's blade is straight and rigid.
    """
    rows = []
    for line in axis_text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        v = [float(x) for x in line.split()]
        radius, twist, chord, thick = v[2], -v[5], v[6], v[7] / 100.0
        rows.append(
            [f"{radius:.6f}", f"{chord:.6f}", f"{twist + 0.0:.6f}", f"{thick:.6f}",
             nearest_airfoil(thick)]
        )  # fmt: skip
    return rows


def convert_hawc2_blade(axis_file: Path, out_csv: Path) -> None:
    """Write blade.csv from the DTU HAWC2 blade axis file (see :func:`hawc2_blade_rows`)."""
    _write_blade(out_csv, hawc2_blade_rows(axis_file.read_text()))


def convert_sowfa_blade(reference_dir: Path, out_csv: Path) -> None:
    """Write blade.csv from the SOWFA planform of the reference folder (comparison only)."""
    with open(reference_dir / "blade.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    _write_blade(
        out_csv,
        [[r["radius_m"], r["chord_m"], r["twist_deg"], r["rel_thickness"], r["airfoil_name"]]
         for r in rows],
    )  # fmt: skip


def _write_blade(out_csv: Path, rows: list[list[str]]) -> None:
    with open(out_csv, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(BLADE_HEADER)
        w.writerows(rows)


def convert(reference_dir: Path, out_dir: Path, blade_axis_file: Path | None = None) -> None:
    """Write blade.csv, polars/<name>.csv and operating_curve.csv into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "polars").mkdir(exist_ok=True)

    if blade_axis_file is not None:
        convert_hawc2_blade(blade_axis_file, out_dir / "blade.csv")
    else:
        convert_sowfa_blade(reference_dir, out_dir / "blade.csv")

    for name in POLAR_NAMES:
        with open(reference_dir / f"polar_{name}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        with open(out_dir / "polars" / f"{name}.csv", "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["alpha_deg", "cl", "cd"])
            for r in rows:
                w.writerow([_fmt(r["alpha_deg"]), _fmt(r["cl"]), _fmt(r["cd"])])

    text = (reference_dir / "operating_curve.csv").read_text()
    (out_dir / "operating_curve.csv").write_text(text)


if __name__ == "__main__":  # pragma: no cover
    if len(sys.argv) not in (3, 4):
        raise SystemExit(
            "usage: python tools/convert_reference.py REF_DIR OUT_DIR [BLADE_AXIS]"
        )
    convert(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]) if len(sys.argv) == 4 else None)

"""Recorded pitch-actuator time series: the documented CSV format, loading and validation.

CSV format (one row per sample, uniform sampling)::

    # free-text header comments start with '#'
    time_s,pitch_command_deg,pitch_measured_deg
    0.00,2.000,2.004
    0.02,2.000,1.998
    ...

* ``time_s``: sample time [s], strictly increasing, uniform step (jitter below 1 %) of at
  most :data:`MAX_SAMPLE_TIME` (a record in milliseconds is refused with that hint).
* ``pitch_command_deg``: pitch demand sent to the actuator [deg]; it is treated as held
  constant (zero-order hold) from its sample time to the next one.
* ``pitch_measured_deg``: measured blade pitch [deg] at the same instant.

Extra columns are ignored. Inside the code everything is converted to radians. The file is
UTF-8 (a byte-order mark is accepted). Rows are counted from 1: "data row k" is the k-th sample,
"line n" the line of the file. :func:`record_warnings` flags a record whose pitch columns look
like radians.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REQUIRED_COLUMNS = ("time_s", "pitch_command_deg", "pitch_measured_deg")
MIN_SAMPLES = 50
# Relative jitter allowed in the sample step: the fit discretises on the sample grid.
MAX_STEP_JITTER = 0.01
# A command whose range is below this is treated as "never moving" (nothing to identify) [deg].
MIN_COMMAND_RANGE_DEG = 1e-3
# Largest sample step [s]: ten samples per period of the DTU 10 MW pitch servo (about 1 Hz), the
# resolution the fit needs (the synthetic example allows the same).
MAX_SAMPLE_TIME = 0.1
# A record whose pitch values all stay within this many degrees is probably in radians [deg]
# (pi/2 rad: any pitch of a working turbine, written in radians, is below it).
RADIANS_SUSPECT_DEG = math.pi / 2.0


@dataclass(frozen=True)
class ActuatorRecord:
    """A uniformly sampled commanded/measured pitch record (SI units).

    Attributes:
        time: sample times [s], shape (N,).
        command: pitch command [rad], zero-order hold between samples.
        measured: measured pitch [rad].
        source: where the record came from (file name), used in error messages and reports.
    """

    time: np.ndarray
    command: np.ndarray
    measured: np.ndarray
    source: str = "<memory>"

    @property
    def sample_time(self) -> float:
        """Mean sample step [s]."""
        return float((self.time[-1] - self.time[0]) / (len(self.time) - 1))

    def __len__(self) -> int:
        return len(self.time)

    def slice(self, start: int, stop: int | None = None) -> ActuatorRecord:
        """Sub-record of samples ``start:stop`` (times kept as recorded)."""
        return ActuatorRecord(
            self.time[start:stop], self.command[start:stop], self.measured[start:stop], self.source
        )


def _row(k: int, lines: Sequence[int] | None) -> str:
    """'data row k' (1-based sample number), with its file line when known."""
    return f"data row {k}" + (f" (line {lines[k - 1]})" if lines is not None else "")


def _check_sample_time(src: str, mean_step: float) -> None:
    """Refuse a sample step above MAX_SAMPLE_TIME; say so when the time looks like ms."""
    if mean_step <= MAX_SAMPLE_TIME:
        return
    hint = (f"; the time looks like milliseconds: give time_s in seconds (divide by 1000, "
            f"step {mean_step / 1000:g} s)" if mean_step / 1000 <= MAX_SAMPLE_TIME else
            "; record the actuator at 10 Hz or faster")
    raise ValueError(f"{src}: time_s steps by {mean_step:g} per sample, more than the "
                     f"{MAX_SAMPLE_TIME:g} s the fit needs (ten samples per period of a 1 Hz "
                     f"pitch servo){hint}")


def validate_record(record: ActuatorRecord, lines: Sequence[int] | None = None) -> None:
    """Raise ValueError (naming ``record.source`` and the problem) if the record is unusable.

    ``lines``: file line (1-based) of each sample, named in the messages next to the data
    row (1-based) when given."""
    src = record.source
    n = len(record.time)
    if not (len(record.command) == n and len(record.measured) == n):
        raise ValueError(f"{src}: columns have different lengths")
    if n < MIN_SAMPLES:
        raise ValueError(f"{src}: too short: {n} samples, at least {MIN_SAMPLES} are needed")
    for name, values in (
        ("time_s", record.time),
        ("pitch_command_deg", record.command),
        ("pitch_measured_deg", record.measured),
    ):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(
                f"{src}: column '{name}' has {bad.size} NaN/inf value(s), first at "
                f"{_row(int(bad[0]) + 1, lines)}"
            )
    steps = np.diff(record.time)
    if np.any(steps <= 0.0):
        row = int(np.flatnonzero(steps <= 0.0)[0]) + 2  # steps[i] ends at sample i + 1 (0-based)
        raise ValueError(f"{src}: time_s is not strictly increasing (at {_row(row, lines)})")
    mean_step = float(np.mean(steps))
    _check_sample_time(src, mean_step)
    jitter = float(np.max(np.abs(steps - mean_step)) / mean_step)
    if jitter > MAX_STEP_JITTER:
        raise ValueError(
            f"{src}: time_s is not uniformly sampled (step jitter {100 * jitter:.2g} % > "
            f"{100 * MAX_STEP_JITTER:g} %); resample the record first"
        )
    command_range = float(np.degrees(np.ptp(record.command)))
    if command_range < MIN_COMMAND_RANGE_DEG:
        raise ValueError(
            f"{src}: pitch_command_deg never moves (range {command_range:.3g} deg): "
            "the record holds no information about the actuator dynamics"
        )


def record_warnings(record: ActuatorRecord) -> list[str]:
    """Doubts about a valid record, for the user to read (the fit goes on): pitch columns whose
    values all stay within +-RADIANS_SUSPECT_DEG look like radians written as degrees."""
    largest = float(np.degrees(max(np.max(np.abs(record.command)),
                                   np.max(np.abs(record.measured)))))
    if largest <= RADIANS_SUSPECT_DEG:
        return [f"{record.source}: every pitch value lies within +-{RADIANS_SUSPECT_DEG:.3g} deg "
                f"(largest {largest:.3g} deg): if pitch_command_deg and pitch_measured_deg are "
                "in radians, multiply them by 180/pi = 57.3; they are read as degrees"]
    return []


def _data_lines(path: Path) -> tuple[list[str], list[int]]:
    """Non-empty, non-comment lines of a UTF-8 text file (BOM accepted) and their line numbers
    (1-based); a binary or non-UTF-8 file is refused naming it."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            numbered = [(n, line) for n, line in enumerate(handle, start=1)
                        if line.strip() and not line.lstrip().startswith("#")]
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a UTF-8 text CSV file ({error.reason} at byte "
                         f"{error.start}); export the record as CSV") from error
    if any("\0" in line for _, line in numbered):
        raise ValueError(f"{path}: not a text CSV file (it contains NUL bytes); export the "
                         "record as CSV")
    return [line for _, line in numbered], [n for n, _ in numbered]


def load_actuator_csv(path: str | Path) -> ActuatorRecord:
    """Read and validate a pitch-actuator CSV (format in the module docstring).

    Raises:
        ValueError: missing file/column, non-numeric value, NaN, time not strictly increasing
            or not uniform, too few samples, or a command that never moves. The message names
            the file and the problem.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ValueError(f"{src}: file not found")
    rows, line_numbers = _data_lines(path)
    if not rows:
        raise ValueError(f"{src}: no header row and no data")
    reader = csv.reader(rows)
    header = [name.strip() for name in next(reader)]
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ValueError(
            f"{src}: missing column(s) {missing}; required columns are {list(REQUIRED_COLUMNS)}, "
            f"found {header}"
        )
    index = [header.index(name) for name in REQUIRED_COLUMNS]
    data = np.empty((len(rows) - 1, 3))
    for row_number, row in enumerate(reader, start=1):
        try:
            data[row_number - 1] = [float(row[i]) for i in index]
        except (ValueError, IndexError) as error:
            where = _row(row_number, line_numbers[1:])
            raise ValueError(f"{src}: {where} is not numeric/complete: {row}") from error
    record = ActuatorRecord(
        time=data[:, 0],
        command=np.radians(data[:, 1]),
        measured=np.radians(data[:, 2]),
        source=path.name,
    )
    # Errors name the full path given by the user.
    validate_record(ActuatorRecord(record.time, record.command, record.measured, source=src),
                    line_numbers[1:])
    return record


def write_actuator_csv(
    path: str | Path, record: ActuatorRecord, comments: Sequence[str] = ()
) -> Path:
    """Write ``record`` in the documented CSV format, with ``comments`` as '#' header lines."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        for line in comments:
            handle.write(f"# {line}\n" if line else "#\n")
        handle.write(",".join(REQUIRED_COLUMNS) + "\n")
        for t, c, m in zip(
            record.time, np.degrees(record.command), np.degrees(record.measured), strict=True
        ):
            handle.write(f"{t:.4f},{c:.5f},{m:.5f}\n")
    return path

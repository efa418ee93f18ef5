"""Our landmark CSV: a ``time`` column (s) and ``NAME_x, NAME_y, NAME_z`` columns (m).

Names are the model's landmarks (``R_ASIS, L_ASIS, SUPRASTERNALE, R_ACROMION, R_ELBOW,
R_WRIST``) or any others; empty cells and ``nan`` are missing samples.
"""

from __future__ import annotations

import csv
import io
import math
import re
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import TrialFormatError

_EMPTY_CELL = re.compile(r"(?m)(?:^|(?<=,))[ \t]*(?=,|\r?$)")


def _fast_table(lines: list[str], width: int) -> NDArray[np.float64] | None:
    """The numbers of well-formed rows in one vectorised pass (empty cells as NaN), or None
    when anything is unusual: :func:`_exact_table` then says exactly what."""
    text = "".join(lines).rstrip("\r\n")
    if " " in text or "\t" in text:
        text = _EMPTY_CELL.sub("nan", text)  # empty (or blank) cells are missing samples
    elif "," in (text[:1], text[-1:]) or any(m in text for m in (",,", ",\n", ",\r", "\n,")):
        # The same without blanks, by plain replacements (the regex takes seconds on 100 MB).
        # Twice for ",,": a run of n commas has n - 1 empty cells, the first pass fills every
        # other one.
        text = text.replace(",,", ",nan,").replace(",,", ",nan,")
        text = text.replace("\n,", "\nnan,").replace(",\n", ",nan\n").replace(",\r", ",nan\r")
        text = ("nan" if text[:1] == "," else "") + text + ("nan" if text[-1:] == "," else "")
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None
    return data if data.shape == (len(lines), width) else None


def _exact_table(
    p: Path, lines: list[str], header: list[str], numbers: list[int] | None = None
) -> NDArray[np.float64]:
    """Cell by cell, with the line (``numbers``: each of ``lines``' line in the file, by default
    the lines after a header) and column of the first cell that is not a number."""
    if numbers is None:
        numbers = list(range(2, len(lines) + 2))
    try:
        body = [(n, r) for n, r in zip(numbers, csv.reader(lines)) if any(c.strip() for c in r)]
    except csv.Error as exc:
        raise TrialFormatError(f"{p}: cannot read as a text CSV ({exc})") from None
    data = np.full((len(body), len(header)), np.nan)
    for i, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise TrialFormatError(
                f"{p}: line {line} has {len(row)} cells, the header {len(header)}"
            )
        for j, cell in enumerate(row):
            cell = cell.strip()
            if cell and cell.lower() != "nan":
                try:
                    data[i, j] = float(cell)
                except ValueError:
                    raise TrialFormatError(
                        f"{p}: line {line}, column {header[j]!r}: {cell!r} is not a number"
                    ) from None
    return data


def _is_blank(line: str) -> bool:
    """A line that only looks like a row: nothing but separators and white space (any: tabs,
    no-break spaces, form feeds, line ends), as the cell-by-cell reader sees it too."""
    rest = line.strip(" \t\r\n,")  # what a row of numbers is tested with: one call
    return not rest or (rest[0].isspace() and not rest.replace(",", "").strip())


def _whole_file_table(p: Path, width: int) -> NDArray[np.float64] | None:
    """Every line after the first, parsed by numpy straight from the file (no Python string
    per line: a large file costs its numbers' memory only), or None when that reader refuses
    anything (an empty cell, a line of blanks, a word): the line-by-line path then decides."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            data = np.loadtxt(
                p, delimiter=",", skiprows=1, ndmin=2, comments=None, encoding="utf-8-sig"
            )
    except (ValueError, OSError, UnicodeDecodeError):
        return None
    if data.size == 0:  # numpy skips empty lines: a header and nothing else
        return np.empty((0, width))
    return data if data.shape[1] == width else None


def _header(p: Path, line: str) -> list[str]:
    try:
        first = next(csv.reader([line]), None)
    except csv.Error as exc:
        raise TrialFormatError(f"{p}: cannot read as a text CSV ({exc})") from None
    if first is None:
        raise TrialFormatError(f"{p}: the file is empty")
    header = [h.strip() for h in first]
    if not header or header[0].lower() != "time":
        raise TrialFormatError(
            f"{p}: the first column must be 'time' (s), then NAME_x, NAME_y, NAME_z in metres; "
            f"got {header[:4]}"
        )
    names: dict[str, None] = {}  # ordered and hashed: linear in the number of columns
    for h in header[1:]:
        if len(h) < 3 or h[-2:] not in ("_x", "_y", "_z"):
            raise TrialFormatError(f"{p}: column {h!r} is not NAME_x, NAME_y or NAME_z")
        names.setdefault(h[:-2], None)
    columns = set(header)
    if len(columns) < len(header):  # the last of two columns would win, silently
        twice = sorted(h for h, n in Counter(header).items() if n > 1)
        raise TrialFormatError(f"{p}: column(s) {', '.join(twice)} appear more than once")
    for name in names:
        for ax in "xyz":
            if f"{name}_{ax}" not in columns:
                raise TrialFormatError(f"{p}: landmark {name} has no column {name}_{ax}")
    return header


def read_landmark_csv(
    path: str | Path,
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """``(times (T,), {name: (T, 3)})`` from a landmark CSV. Lines that only look like rows
    (spaces, tabs, commas) are skipped, before the header too."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            line = fh.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise TrialFormatError(f"{p}: cannot read as a text CSV ({exc})") from None
    data = None
    if not _is_blank(line):
        # The usual file: the header on its first line and well-formed rows under it.
        header = _header(p, line)
        data = _whole_file_table(p, len(header))
    if data is None:
        try:
            with p.open(newline="", encoding="utf-8-sig") as fh:
                # Blank lines are dropped as they are read (our CSV has no quoted line breaks):
                # a header and millions of empty lines cost little time and no memory.
                lines: list[str] = []
                numbers: list[int] = []  # each kept line's number in the file, for the errors
                for n, line in enumerate(fh, 1):
                    if not _is_blank(line):
                        lines.append(line)
                        numbers.append(n)
        except (OSError, UnicodeDecodeError) as exc:
            raise TrialFormatError(f"{p}: cannot read as a text CSV ({exc})") from None
        if not lines:
            raise TrialFormatError(f"{p}: the file is empty")
        header = _header(p, lines[0])
        if len(lines) > 1:
            data = _fast_table(lines[1:], len(header))
            if data is None:
                data = _exact_table(p, lines[1:], header, numbers[1:])
    if data is None or len(data) == 0:
        raise TrialFormatError(f"{p}: the file has a header but no frames")
    times = data[:, 0]
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise TrialFormatError(f"{p}: the time column must be present in every row and increase")
    col = {h: j for j, h in enumerate(header)}
    names = dict.fromkeys(h[:-2] for h in header[1:])
    marks = {n: data[:, [col[f"{n}_x"], col[f"{n}_y"], col[f"{n}_z"]]] for n in names}
    return times, marks


def write_landmark_csv(path: str | Path, times, landmarks: dict) -> None:
    """Write times (T,) s, exactly (the shortest decimal that reads back as the same float),
    and ``{name: (T, 3)}`` in metres (to the micrometre); NaN is written as an empty cell."""
    names = list(landmarks)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["time"] + [f"{n}_{a}" for n in names for a in "xyz"])
        for i, t in enumerate(np.asarray(times, dtype=float)):
            row = [repr(float(t))]  # every digit: the rate read back is the one written
            for n in names:
                row += ["" if not math.isfinite(v) else f"{v:.6f}" for v in landmarks[n][i]]
            w.writerow(row)

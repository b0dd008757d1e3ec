"""Readers for ground-motion records: PEER NGA AT2, two-column time/acceleration text, CSV.

Every reader converts the acceleration to SI (m/s^2) here, at the edge, and returns a frozen
:class:`GroundMotion`. Every problem with a file is a one-line :class:`MotionError` naming the
file, what is wrong and how to fix it, so that the CLI can print it without a traceback.

Formats
-------
PEER NGA AT2 (``.at2``)
    Three free-text header lines (the third names the units, ``... IN UNITS OF G``), a fourth
    line with the number of points and the time step, then the values, usually five a line;
    only the last data line may be short. Both header styles are accepted, with any spacing:
    ``NPTS=   7999, DT=   .0050 SEC,`` (NGA-West2) and ``  4000    0.0050    NPTS, DT`` (NGA-West1).
Two-column text (``.txt``, ``.dat``, ``.acc``, ``.tsv``, ``.th``)
    ``time acceleration`` a line, separated by whitespace, a comma, a semicolon or a tab, with
    a decimal point or (when the separator is not a comma) a decimal comma; ``#`` starts a
    comment. Descriptive lines and a column header (``Time[s] Accel[g]``) may precede the
    data, as several record collections ship them. The time column must be uniform.
CSV (``.csv``)
    A header row naming a time column (``time``, ``t``, ``time_s`` ...) and an acceleration
    column (``acc``, ``accel``, ``acceleration``, ``accel_g`` ...); other columns are ignored.
    Separated by commas, or by semicolons with decimal commas (what spreadsheets write in
    much of Europe); a UTF-8 byte-order mark is skipped.

Units: ``g`` (default, the convention of strong-motion records), ``m/s^2``, ``cm/s^2`` (gal),
``mm/s^2``, spelled in any of the usual ways (``CM/SEC**2``, ``cm/s2``, ``M/S/S``, ``gal`` ...).
A header that states its units (``accel_g``, ``acc (m/s^2)``, AT2's ``UNITS OF G``) is used when
``units`` is not given; an explicit ``units`` that contradicts the file is an error.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.errors import MotionError, RecordFormatError
from shaketable.units import G

__all__ = [
    "FORMATS",
    "UNITS",
    "GroundMotion",
    "read",
    "read_at2",
    "read_csv",
    "read_two_column",
]

# Factor to m/s^2 for each accepted spelling of the units (after :func:`normalize_units`).
UNITS: dict[str, float] = {
    "g": G,
    "m/s^2": 1.0,
    "m/s2": 1.0,
    "m/s/s": 1.0,
    "m_s2": 1.0,
    "mps2": 1.0,
    "cm/s^2": 0.01,
    "cm/s2": 0.01,
    "cm/s/s": 0.01,
    "cm/sec/sec": 0.01,
    "cm_s2": 0.01,
    "gal": 0.01,
    "mm/s^2": 0.001,
}

# Extension -> format name. Unknown extensions are an error unless ``format`` is given.
FORMATS: dict[str, str] = {
    ".at2": "at2",
    ".csv": "csv",
    ".txt": "two-column",
    ".dat": "two-column",
    ".acc": "two-column",
    ".tsv": "two-column",
    ".th": "two-column",
}


# A bound on a record's samples, far above any recorded ground motion (the strongest is about
# 4.4 g, Iwate-Miyagi 2008): a sample beyond it is a unit mistake or a corrupt value.
MAX_GROUND_ACCEL_G = 100.0


@dataclass(frozen=True, eq=False)
class GroundMotion:
    """One horizontal ground-acceleration record, uniformly sampled, in SI units.

    Attributes
    ----------
    name : str
        The record's name.
    dt_s : float
        The sample interval.
    accel_m_s2 : ndarray
        The acceleration, a read-only float64 copy.
    source : str
        Where it came from: a path or the built-in library.
    metadata : dict
        What the file says (event, station, units ...).
    """

    name: str
    dt_s: float
    accel_m_s2: np.ndarray
    source: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"ground motion {self.name!r}"
        if not isinstance(self.dt_s, int | float) or isinstance(self.dt_s, bool):
            raise MotionError(f"{where}: dt_s = {self.dt_s!r}: expected a number; fix the value")
        if not math.isfinite(self.dt_s) or self.dt_s <= 0:
            raise MotionError(
                f"{where}: time step dt_s = {_num(self.dt_s)}: expected a finite value > 0; "
                "fix the time step"
            )
        a = np.array(self.accel_m_s2, dtype=np.float64, copy=True)
        if a.ndim != 1 or a.size < 2:
            raise MotionError(
                f"{where}: acceleration of shape {a.shape}: expected a 1-D series of at least "
                "2 samples; give the whole record"
            )
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise MotionError(
                f"{where}: acceleration sample {int(bad[0])} is {_num(a[bad[0]])}: expected finite "
                "values; repair or remove the bad samples"
            )
        peak = int(np.argmax(np.abs(a)))
        if abs(a[peak]) > MAX_GROUND_ACCEL_G * G:
            raise MotionError(
                f"{where}: acceleration sample {peak} is {a[peak] / G:.4g} g: expected a ground "
                f"acceleration below {MAX_GROUND_ACCEL_G:g} g (the strongest recorded is about "
                "4 g); check the record's units or repair the sample"
            )
        a.flags.writeable = False
        object.__setattr__(self, "dt_s", float(self.dt_s))
        object.__setattr__(self, "accel_m_s2", a)
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def npts(self) -> int:
        return int(self.accel_m_s2.size)

    @property
    def duration_s(self) -> float:
        return (self.npts - 1) * self.dt_s

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.npts) * self.dt_s

    @property
    def pga_m_s2(self) -> float:
        return float(np.max(np.abs(self.accel_m_s2)))

    @property
    def pga_g(self) -> float:
        return self.pga_m_s2 / G

    def __repr__(self) -> str:
        return (
            f"GroundMotion(name={self.name!r}, dt_s={self.dt_s:g}, npts={self.npts}, "
            f"pga_g={self.pga_g:.3f}, source={self.source!r})"
        )


# ---------------------------------------------------------------------------------------------
# helpers


def normalize_units(units: str) -> str:
    """One spelling per unit: ``CM/SEC**2``, ``cm/s2``, ``cm/s/s``, ``cm/sec^2`` -> ``cm/s^2``."""
    u = units.strip().lower().replace(" ", "").rstrip(",.;:")
    u = u.replace("**", "^").replace("²", "^2").replace("sec", "s")
    u = re.sub(r"/s/s$", "/s^2", u)
    u = re.sub(r"/s2$", "/s^2", u)
    return {"m_s2": "m/s^2", "mps2": "m/s^2", "cm_s2": "cm/s^2", "gals": "gal"}.get(u, u)


def _factor(units: str) -> float | None:
    return UNITS.get(normalize_units(units))


def _units_factor(units: str, path: Path) -> float:
    factor = _factor(units)
    if factor is None:
        raise MotionError(f"{path}: units {units!r} not understood; use one of g, m/s^2, cm/s^2")
    return factor


def _same_units(a: str, b: str) -> bool:
    return _factor(a) == _factor(b)


def _num(x: float) -> str:
    """A number for a message: ``0.03``, ``nan``, never ``np.float64(0.03)``."""
    return f"{float(x):g}"


def _read_text(path: Path) -> str:
    if not path.exists():
        raise MotionError(f"motion file {str(path)!r} not found; check the path")
    if not path.is_file():
        raise MotionError(f"motion file {str(path)!r} is not a file; give the path of a record")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MotionError(
            f"{path}: cannot be read ({exc.strerror}); check its permissions"
        ) from None
    try:
        # UTF-8 (which ASCII records are), skipping the byte-order mark spreadsheets write.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        # Else latin-1, which never fails: a stray byte shows up as a malformed number with
        # its line number rather than as an opaque decoding error.
        text = raw.decode("latin-1")
    if not text.strip():
        raise MotionError(f"{path}: the file is empty; download or export the record again")
    return text


# A Fortran-style real: 1, 1., .5, -1.5E-03, 1.5D+02.
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"
# Glued values only occur in E-format output, each glued piece starting with its sign.
_E_NUM = r"(?:\d+\.?\d*|\.\d+)[EeDd][-+]?\d+"
_GLUED_RE = re.compile(rf"[-+]?{_E_NUM}(?:[-+]{_E_NUM})+")
_E_PIECE_RE = re.compile(rf"[-+]?{_E_NUM}")


def _parse_float(token: str) -> float:
    return float(token.replace("D", "E").replace("d", "e"))


def _is_number(token: str) -> bool:
    try:
        _parse_float(token)
    except ValueError:
        return False
    return True


def _tokens_to_floats(tokens: list[str], path: Path, lineno: int) -> list[float]:
    out: list[float] = []
    for tok in tokens:
        try:
            out.append(_parse_float(tok))
            continue
        except ValueError:
            pass
        # Fixed-width Fortran output can glue a negative value to the previous one
        # ("-.14E-03-.15E-03"); split such a token only when it is wholly numbers.
        if _GLUED_RE.fullmatch(tok):
            out.extend(_parse_float(m) for m in _E_PIECE_RE.findall(tok))
            continue
        raise MotionError(
            f"{path}: line {lineno}: {tok!r} is not a number; fix or remove that value"
        )
    return out


def _check_finite(values: np.ndarray, lines: np.ndarray, path: Path, what: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise MotionError(
            f"{path}: line {int(lines[i])}: {what} value {_num(values[i])} (sample {i}) is not "
            "finite; "
            "repair or remove the bad samples"
        )


# ---------------------------------------------------------------------------------------------
# PEER AT2

_NEW_HDR = re.compile(rf"NPTS\s*=\s*(?P<npts>{_NUM})\s*,?\s*DT\s*=\s*(?P<dt>{_NUM})", re.IGNORECASE)
_OLD_HDR = re.compile(
    rf"^\s*(?P<npts>{_NUM})\s*,?\s+(?P<dt>{_NUM})\s*,?\s*(?:SEC\s*,?\s*)?NPTS\s*,\s*DT",
    re.IGNORECASE,
)
_AT2_UNITS = re.compile(r"UNITS\s+OF\s+(?P<units>[^\s,;]+)", re.IGNORECASE)


def read_at2(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read a PEER NGA AT2 file (old or new header), acceleration converted to m/s^2."""
    p = Path(path)
    text = _read_text(p)
    lines = text.splitlines()

    # The NPTS/DT line is line 4 in every PEER file; look a little further in case a header
    # line was added or removed by hand, but no further than the header could reasonably be.
    hdr_idx = None
    match = None
    style = ""
    for i, line in enumerate(lines[:10]):
        m = _NEW_HDR.search(line)
        if m:
            hdr_idx, match, style = i, m, "new"
            break
        m = _OLD_HDR.search(line)
        if m:
            hdr_idx, match, style = i, m, "old"
            break
    if hdr_idx is None or match is None:
        raise RecordFormatError(
            f"{p}: no 'NPTS= ..., DT= ...' line in the first 10 lines: not a PEER AT2 file; "
            "check the file, or if it is two-column text or CSV name it .txt or .csv"
        )

    npts_txt, dt_txt = match.group("npts"), match.group("dt")
    npts_f = _parse_float(npts_txt)
    if npts_f != int(npts_f) or npts_f < 2:
        raise MotionError(
            f"{p}: line {hdr_idx + 1}: NPTS = {npts_txt}: expected a whole number of points "
            ">= 2; fix NPTS in the header to the number of values in the file"
        )
    npts = int(npts_f)
    dt = _parse_float(dt_txt)
    if not math.isfinite(dt) or dt <= 0:
        raise MotionError(
            f"{p}: line {hdr_idx + 1}: DT = {dt_txt}: expected a time step > 0 s; "
            "fix DT in the header"
        )

    header = [ln.rstrip() for ln in lines[:hdr_idx]]
    file_units = None
    for ln in header:
        m = _AT2_UNITS.search(ln)
        if m:
            file_units = normalize_units(m.group("units"))
            break
    if file_units is not None and _factor(file_units) is None:
        raise MotionError(
            f"{p}: header says units {file_units!r}, not understood; expected G, CM/S^2 "
            "(CM/SEC**2, CM/S/S, GAL), MM/S^2 or M/S^2 (this reader handles acceleration "
            "records only)"
        )
    if units is not None and file_units is not None and not _same_units(units, file_units):
        raise MotionError(
            f"{p}: units {units!r} given but the header says {file_units!r}; "
            "omit the units option or fix the header"
        )
    used_units = units or file_units or "g"
    factor = _units_factor(used_units, p)

    values: list[float] = []
    value_lines: list[int] = []
    per_line: list[tuple[int, int]] = []  # (line number, count) of non-empty data lines
    for j in range(hdr_idx + 1, len(lines)):
        toks = lines[j].replace(",", " ").split()
        if not toks:
            continue
        vals = _tokens_to_floats(toks, p, j + 1)
        values.extend(vals)
        value_lines.extend([j + 1] * len(vals))
        per_line.append((j + 1, len(vals)))

    n = len(values)
    if n == 0:
        raise MotionError(
            f"{p}: header says NPTS = {npts} but the file holds no values; the record is "
            "truncated: download it again"
        )
    # PEER writes a fixed number of values a line; a short line before the last one means a
    # lost or corrupted piece, even if the total happens to be right.
    width = per_line[0][1]
    for lineno, count in per_line[:-1]:
        if count != width:
            raise MotionError(
                f"{p}: line {lineno} holds {count} values where the file's lines hold {width}; "
                "only the last data line may be short: the record is corrupted, download it again"
            )
    if n < npts:
        raise MotionError(
            f"{p}: truncated: header says NPTS = {npts} but the file holds only {n} values; "
            "download the record again (or fix NPTS if the header is wrong)"
        )
    if n > npts:
        raise MotionError(
            f"{p}: the file holds {n} values, more than the header's NPTS = {npts}; "
            "fix NPTS in the header or remove the extra values"
        )

    acc = np.asarray(values, dtype=np.float64)
    _check_finite(acc, np.asarray(value_lines), p, "acceleration")
    meta: dict[str, Any] = {
        "format": f"PEER AT2 ({style} header)",
        "header": header,
        "title": header[1].strip() if len(header) > 1 else "",
        "units_in_file": used_units,
        "npts": npts,
        "dt_s": dt,
    }
    return GroundMotion(name=p.stem, dt_s=dt, accel_m_s2=acc * factor, source=str(p), metadata=meta)


# ---------------------------------------------------------------------------------------------
# two-column text and CSV

_TIME_NAMES = {"t", "time", "times", "time_s", "t_s", "time(s)", "time[s]", "seconds", "sec", "s"}
_ACC_PREFIXES = ("acc", "accel", "acceleration", "a", "ag", "ground_acc", "ground_accel")


def _header_units(name: str) -> str | None:
    """Units stated in a column name (``accel_g``, ``acc (m/s^2)``, ``a[gal]``), else None."""
    n = name.strip().lower().replace(" ", "")
    m = re.search(r"[\(\[](.+?)[\)\]]", n)
    if m:
        u = normalize_units(m.group(1))
        return u if u in UNITS else None
    for suffix in ("_m_s2", "_m/s^2", "_mps2", "_cm_s2", "_gal", "_g"):
        if n.endswith(suffix):
            return {
                "_m_s2": "m/s^2",
                "_m/s^2": "m/s^2",
                "_mps2": "m/s^2",
                "_cm_s2": "cm/s^2",
                "_gal": "gal",
                "_g": "g",
            }[suffix]
    return None


def _base_name(name: str) -> str:
    n = name.strip().lower().replace(" ", "")
    n = re.sub(r"[\(\[].*?[\)\]]", "", n)
    for suffix in ("_m_s2", "_m/s^2", "_mps2", "_cm_s2", "_gal", "_g", "_s"):
        if n.endswith(suffix) and n != suffix.lstrip("_"):
            n = n[: -len(suffix)]
            break
    return n


def _finish_series(
    t: np.ndarray,
    a: np.ndarray,
    lines: np.ndarray,
    path: Path,
    units: str | None,
    file_units: str | None,
    fmt: str,
    extra: dict[str, Any],
) -> GroundMotion:
    if units is not None and file_units is not None and not _same_units(units, file_units):
        raise MotionError(
            f"{path}: units {units!r} given but the header says {file_units!r}; "
            "omit the units option or fix the header"
        )
    used = units or file_units or "g"
    factor = _units_factor(used, path)
    _check_finite(t, lines, path, "time")
    _check_finite(a, lines, path, "acceleration")
    if t.size < 2:
        raise MotionError(
            f"{path}: only {t.size} sample(s); a record needs at least 2: give the whole record"
        )
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise MotionError(
            f"{path}: line {int(lines[i + 1])}: time {_num(t[i + 1])} does not increase "
            f"(previous {_num(t[i])}): non-positive time step; sort the rows or fix the time column"
        )
    dt = float((t[-1] - t[0]) / (t.size - 1))
    # Compare each sample with the uniform grid rather than step with step: times printed to
    # a few decimals make individual steps jitter, while a missing or repeated sample shifts
    # the grid by a sizeable fraction of a step.
    dev = np.abs(t - (t[0] + dt * np.arange(t.size)))
    worst = int(np.argmax(dev))
    if dev[worst] > 0.01 * dt:
        raise MotionError(
            f"{path}: line {int(lines[worst])}: time {_num(t[worst])} is {dev[worst]:.3g} s off a "
            f"uniform step of {dt:.6g} s: the time column is not uniform; resample the record "
            "to a constant time step first"
        )
    meta = {
        "format": fmt,
        "units_in_file": used,
        "npts": int(t.size),
        "dt_s": dt,
        "t0_s": float(t[0]),
        **extra,
    }
    return GroundMotion(
        name=path.stem, dt_s=dt, accel_m_s2=a * factor, source=str(path), metadata=meta
    )


# A number written with a decimal comma: "0,01", "-1,5E-03".
_DECIMAL_COMMA = re.compile(r"[-+]?\d*,\d+(?:[EeDd][-+]?\d+)?")


def _split_fields(line: str) -> list[str]:
    """The fields of a two-column line: whitespace, ';' or tab separated, else ',' separated.

    When the separator is not a comma, a comma inside a field is a decimal comma.
    """
    toks = [t.strip(",") for t in re.split(r"[\s;]+", line)]
    toks = [t for t in toks if t]
    if len(toks) == 1:
        return [t.strip() for t in toks[0].split(",") if t.strip()]
    return [t.replace(",", ".") if _DECIMAL_COMMA.fullmatch(t) else t for t in toks]


def _header_line_units(header: str) -> str | None:
    """The acceleration's units in a column header: ``Time[s] Accel[g]``, ``t_s accel_m_s2``."""
    stated = [normalize_units(u) for u in re.findall(r"[\(\[]([^\)\]]+)[\)\]]", header)]
    stated = [u for u in stated if u in UNITS]
    if stated:
        return stated[-1]
    cols = _split_fields(header)
    return _header_units(cols[1]) if len(cols) >= 2 else None


def _looks_like_data(toks: list[str]) -> bool:
    """A line meant as a data row: two fields, the first a number (so a bad value is an error,
    not silently taken for a descriptive line)."""
    return len(toks) == 2 and _is_number(toks[0])


def read_two_column(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read ``time acceleration`` rows (whitespace, comma or semicolon separated); default g.

    Lines before the first data row that are not data (a title, a station, a column header)
    are kept as the file's preamble; the last of them, when it names columns, may state the
    units (``Time[s] Accel[g]``).
    """
    p = Path(path)
    text = _read_text(p)
    rows: list[list[float]] = []
    row_lines: list[int] = []
    preamble: list[str] = []
    for j, raw in enumerate(text.splitlines()):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        toks = _split_fields(line)
        if not rows and not _looks_like_data(toks) and not all(_is_number(t) for t in toks):
            preamble.append(line)
            continue
        if len(toks) != 2:
            raise MotionError(
                f"{p}: line {j + 1} has {len(toks)} values, expected 2 (time acceleration); "
                "fix that line or use a CSV with a header for more columns"
            )
        rows.append(_tokens_to_floats(toks, p, j + 1))
        row_lines.append(j + 1)
    if not rows:
        raise MotionError(
            f"{p}: no data rows (only comments or a header); the file is empty: export the "
            "record again"
        )
    header = preamble[-1] if preamble else None
    file_units = _header_line_units(header) if header is not None else None
    arr = np.asarray(rows, dtype=np.float64)
    extra: dict[str, Any] = {}
    if header is not None:
        extra = {"header": header, "preamble": preamble}
    return _finish_series(
        arr[:, 0],
        arr[:, 1],
        np.asarray(row_lines),
        p,
        units,
        file_units,
        "two-column text",
        extra,
    )


def _csv_dialect(lines: list[str]) -> tuple[str, bool]:
    """(separator, decimal comma) of a CSV from its first non-comment line.

    A semicolon in the header means the European convention: ';' between fields and a
    decimal comma in the numbers. A tab without commas means a tab-separated export.
    """
    first = next((ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")), "")
    if ";" in first:
        return ";", True
    if "\t" in first and "," not in first:
        return "\t", False
    return ",", False


def read_csv(path: str | Path, units: str | None = None) -> GroundMotion:
    """Read a CSV with a header row naming a time and an acceleration column."""
    p = Path(path)
    text = _read_text(p)
    # Keep the physical line numbers for messages: blank out comment lines instead of dropping.
    lines = ["" if ln.lstrip().startswith("#") else ln for ln in text.splitlines()]
    sep, decimal_comma = _csv_dialect(lines)
    reader = csv.reader(io.StringIO("\n".join(lines)), delimiter=sep)
    header: list[str] | None = None
    header_line = 0
    rows: list[list[str]] = []
    row_lines: list[int] = []
    for row in reader:
        lineno = reader.line_num
        if not any(c.strip() for c in row):
            continue
        if header is None:
            header, header_line = [c.strip() for c in row], lineno
            continue
        rows.append(row)
        row_lines.append(lineno)
    if header is None:
        raise MotionError(f"{p}: the file is empty; export the record again")
    bases = [_base_name(h) for h in header]
    t_col = next((i for i, b in enumerate(bases) if b in _TIME_NAMES), None)
    a_col = next(
        (i for i, b in enumerate(bases) if i != t_col and b.startswith(_ACC_PREFIXES)), None
    )
    if t_col is None or a_col is None:
        raise MotionError(
            f"{p}: line {header_line}: header {header!r} (fields separated by {sep!r}) lacks "
            f"a {'time' if t_col is None else 'acceleration'} column; name the columns "
            "e.g. 'time_s,accel_g'"
        )
    if not rows:
        raise MotionError(f"{p}: a header but no data rows; export the record again")
    t_vals: list[float] = []
    a_vals: list[float] = []
    for row, lineno in zip(rows, row_lines, strict=True):
        # Trailing empty fields (a trailing separator) are harmless; extra values are not:
        # "0,01,0,5" under a two-column header is decimal commas, and guessing would be wrong.
        while len(row) > len(header) and not row[-1].strip():
            row = row[:-1]
        if len(row) <= max(t_col, a_col) or len(row) > len(header):
            hint = (" (decimal commas in a comma-separated file? save it with ';' between "
                    "fields, or '.' as the decimal mark)" if len(row) > len(header) else "")
            raise MotionError(
                f"{p}: line {lineno} has {len(row)} fields, the header {len(header)}; fix that "
                f"row{hint}"
            )
        fields = [row[t_col].strip(), row[a_col].strip()]
        if decimal_comma:
            fields = [f.replace(",", ".") for f in fields]
        tv, av = _tokens_to_floats(fields, p, lineno)
        t_vals.append(tv)
        a_vals.append(av)
    file_units = _header_units(header[a_col])
    return _finish_series(
        np.asarray(t_vals),
        np.asarray(a_vals),
        np.asarray(row_lines),
        p,
        units,
        file_units,
        "CSV",
        {"columns": [header[t_col], header[a_col]], "separator": sep},
    )


def read(path: str | Path, format: str | None = None, units: str | None = None) -> GroundMotion:
    """Read a record, choosing the reader by ``format`` or else by the file's extension.

    Parameters
    ----------
    path : str or Path
        The record file.
    format : str, optional
        ``at2``, ``two-column`` or ``csv``; default: by the extension (.AT2, .csv, else
        two-column text).
    units : str, optional
        One of :data:`UNITS`, when the file does not state them.

    Returns
    -------
    GroundMotion
        The acceleration in m/s^2.

    Raises
    ------
    MotionError
        The file is missing, unreadable or not a record of that format.
    """
    p = Path(path)
    if format is None:
        fmt = FORMATS.get(p.suffix.lower())
        if fmt is None:
            if not p.exists():
                raise MotionError(f"motion file {str(p)!r} not found; check the path")
            raise RecordFormatError(
                f"{p}: unknown record format (extension {p.suffix or 'none'!r}); expected "
                f"{', '.join(sorted(FORMATS))}: rename the file with the extension of its "
                "format (.AT2 for PEER, .txt for two-column text, .csv)"
            )
    else:
        fmt = format.strip().lower().replace("_", "-")
        if fmt in ("two-col", "twocolumn", "txt", "text"):
            fmt = "two-column"
    if fmt == "at2":
        return read_at2(p, units)
    if fmt == "two-column":
        return read_two_column(p, units)
    if fmt == "csv":
        return read_csv(p, units)
    raise MotionError(f"format {format!r} not known; use at2, two-column or csv")

"""Result tables of :func:`stereo.evaluate.evaluate_dataset` rows: text, Markdown, CSV and JSON.

The *wide* table (:func:`format_table`) has one line per scene x method, one column per region holding the
benchmark's metric, and the method's time on the scene; after each dataset's scenes come ``mean`` lines per
method (the average over the scenes evaluated without error). CSV and JSON hold the *long* rows (every
metric, one row per scene x method x region). In JSON, non-finite numbers (NaN for "no pixel", ``inf`` for
a quantile beyond the valid predictions) are written as ``null``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Iterable, Sequence

FIRST = ("dataset", "scene", "method", "region", "metric", "value", "time_s")


def _columns(rows: Sequence[dict], first: Sequence[str] = FIRST) -> list[str]:
    cols = [c for c in first if any(c in r for r in rows)] if rows else list(first)
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    if "error" in cols:
        cols.remove("error")
        cols.append("error")
    return cols


def to_csv(rows: Sequence[dict], *, first: Sequence[str] = FIRST) -> str:
    """The long rows as CSV text.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`stereo.evaluate.evaluate_dataset`.
    first : sequence of str, default FIRST
        Columns that come first when they occur; the others follow in order of appearance, ``error`` last.

    Returns
    -------
    str
        CSV with a header line; floats with 6 significant digits.
    """
    buf = io.StringIO()
    cols = _columns(rows, first)
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _finite(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def to_json(rows: Sequence[dict]) -> str:
    """The long rows as a JSON list of objects.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`stereo.evaluate.evaluate_dataset`.

    Returns
    -------
    str
        Indented JSON; non-finite numbers as ``null``.
    """
    return json.dumps([{k: _finite(v) for k, v in r.items()} for r in rows], indent=1)


def regions_of(rows: Iterable[dict]) -> list[str]:
    """The regions that occur in ``rows``, in order of first appearance.

    Parameters
    ----------
    rows : iterable of dict
        Result rows (rows with an empty region are skipped).

    Returns
    -------
    list of str
    """
    out: list[str] = []
    for r in rows:
        if r.get("region") and r["region"] not in out:
            out.append(r["region"])
    return out


def _mean(vals):
    vals = [v for v in vals if isinstance(v, (int, float)) and math.isfinite(v)]
    return sum(vals) / len(vals) if vals else float("nan")


def wide_rows(rows: Sequence[dict], *, means: bool = True) -> tuple[list[str], list[list]]:
    """The wide table (see module docstring).

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`stereo.evaluate.evaluate_dataset`.
    means : bool, default True
        Add per-method ``mean (n)`` lines after each dataset with more than one scene.

    Returns
    -------
    header : list of str
        ``dataset, scene, method, metric, <regions...>, time_s``.
    lines : list of list
        Values are numbers, or ``"error"`` strings for a failed scene x method.
    """
    regions = regions_of(rows)
    header = ["dataset", "scene", "method", "metric", *regions, "time_s"]
    groups: dict[tuple, dict] = {}
    for r in rows:
        key = (r["dataset"], r["scene"], r["method"])
        g = groups.setdefault(key, {"metric": r["metric"], "time_s": r.get("time_s", float("nan")), "vals": {},
                                    "error": ""})
        if r.get("error"):
            g["error"] = r["error"]
        elif r.get("region"):
            g["vals"][r["region"]] = r["value"]
    lines: list[list] = []
    datasets = list(dict.fromkeys(k[0] for k in groups))
    for ds in datasets:
        keys = [k for k in groups if k[0] == ds]
        methods = list(dict.fromkeys(k[2] for k in keys))
        for k in keys:
            g = groups[k]
            if g["error"]:
                lines.append([ds, k[1], k[2], g["metric"], *["error"] * len(regions), g["time_s"]])
            else:
                lines.append([ds, k[1], k[2], g["metric"], *[g["vals"].get(rg, float("nan")) for rg in regions],
                              g["time_s"]])
        if means and len({k[1] for k in keys}) > 1:
            for m in methods:
                ok = [groups[k] for k in keys if k[2] == m and not groups[k]["error"]]
                if not ok:
                    continue
                lines.append([ds, f"mean ({len(ok)})", m, ok[0]["metric"],
                              *[_mean(g["vals"].get(rg, float("nan")) for g in ok) for rg in regions],
                              _mean(g["time_s"] for g in ok)])
    return header, lines


def _fmt(v, col) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.3f}" if col == "time_s" else f"{v:.2f}"
    return str(v)


def format_table(rows: Sequence[dict], *, markdown: bool = False, means: bool = True) -> str:
    """The wide table as aligned text (or a Markdown table), followed by one line per error.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`stereo.evaluate.evaluate_dataset`.
    markdown : bool, default False
        Markdown table instead of aligned text.
    means : bool, default True
        As for :func:`wide_rows`.

    Returns
    -------
    str
        The table, newline-terminated; NaN shown as ``-``.
    """
    header, lines = wide_rows(rows, means=means)
    cells = [[_fmt(v, header[i]) for i, v in enumerate(ln)] for ln in lines]
    if markdown:
        out = ["| " + " | ".join(header) + " |",
               "|" + "|".join("---" if i < 4 else "---:" for i in range(len(header))) + "|"]
        out += ["| " + " | ".join(c) + " |" for c in cells]
    else:
        widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(header)]
        def line(vals):
            return "  ".join(v.ljust(widths[i]) if i < 4 else v.rjust(widths[i]) for i, v in enumerate(vals)).rstrip()
        out = [line(header)] + [line(c) for c in cells]
    errs = errors_of(rows)
    if errs:
        out.append("")
        out += [f"error: {s} / {m}: {e}" for s, m, e in errs]
    return "\n".join(out) + "\n"


def errors_of(rows: Iterable[dict]) -> list[tuple[str, str, str]]:
    """Every failed scene x method, once.

    Parameters
    ----------
    rows : iterable of dict
        Result rows.

    Returns
    -------
    list of (scene, method, message)
    """
    seen, out = set(), []
    for r in rows:
        if r.get("error"):
            k = (r["scene"], r["method"], r["error"])
            if k not in seen:
                seen.add(k)
                out.append(k)
    return out


def metrics_table(per_region: dict[str, dict], *, fmt: str = "table") -> str:
    """One map's metrics as a table: one line per region.

    Parameters
    ----------
    per_region : dict name -> dict
        :func:`stereo.evaluate.evaluate_regions` output.
    fmt : {"table", "csv", "json"}, default "table"
        Aligned text, CSV or JSON.

    Returns
    -------
    str
        The table.
    """
    rows = [{"region": rg, **m} for rg, m in per_region.items()]
    if fmt == "csv":
        return to_csv(rows, first=("region",))
    if fmt == "json":
        return to_json(rows)
    cols = list(rows[0]) if rows else ["region"]
    cells = [[_fmt(r[c], c) if c != "n" else str(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    lines = ["  ".join(c.ljust(widths[0]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(cols))]
    lines += ["  ".join(v.ljust(widths[0]) if i == 0 else v.rjust(widths[i]) for i, v in enumerate(x)) for x in cells]
    return "\n".join(lines) + "\n"


def write_tables(rows: Sequence[dict], out: str | os.PathLike, *, overwrite: bool = False) -> list[Path]:
    """Write ``results.csv`` (long), ``results.json`` (long) and ``results.md`` (wide) into ``out``, each
    atomically.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`stereo.evaluate.evaluate_dataset`.
    out : str or os.PathLike
        An existing folder.
    overwrite : bool, default False
        Replace existing tables.

    Returns
    -------
    list of pathlib.Path
        The three paths written.
    """
    from ..io import atomic_path

    written = []
    for name, text in (("results.csv", to_csv(rows)), ("results.json", to_json(rows) + "\n"),
                       ("results.md", format_table(rows, markdown=True))):
        p = Path(out) / name
        with atomic_path(p, overwrite=overwrite, what="result table") as tmp:
            tmp.write_text(text)
        written.append(p)
    return written

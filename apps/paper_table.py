"""The reproduction's summary tables, formatted from the records ``auvtrack reproduce`` writes.

The README's table and the documentation's result pages are printed by these functions from
``metrics.json``, so they are what the code computes, never typed in::

    python -m auvtrack.apps.paper_table results/metrics.json

prints the README's table (the paper's four runs); a test flies the four runs and checks that
the README holds exactly this table.
"""

import json
from pathlib import Path

from .outputs import print_table

__all__ = ["PAPER_COLUMNS", "load_records", "paper_table", "extension_table", "variants_table", "main"]

#: The README's columns: (metrics key, header, format).
PAPER_COLUMNS = (
    ("settle_5cm_s", "settle 5 cm (s)", "{:.2f}"),
    ("settle_2cm_s", "settle 2 cm (s)", "{:.2f}"),
    ("pos_rms_ss_m", "pos. RMS t>=50 s (m)", "{:.4f}"),
    ("vel_rms_ss", "vel. err. RMS", "{:.3f}"),
    ("sat_fraction_after_10s", "saturated after 10 s", "{:.1%}"),
    ("max_thrust_N", "max thrust (N)", "{:.1f}"),
    ("thrust_tv_per_s_after_10s", "thrust TV after 10 s (N/s)", "{:.1f}"),
)

_EXTENSION_COLUMNS = (
    ("pos_rms_10_30_m", "pos. RMS 10-30 s (m)", "{:.4f}"),
    ("pos_rms_35_end_m", "pos. RMS 35 s- (m)", "{:.4f}"),
    ("saturation_share", "at a limit", "{:.1%}"),
    ("wrench_error_rms_N", "wrench error RMS (N)", "{:.2f}"),
)

_VARIANT_COLUMNS = (
    ("settle_5cm_s", "settle 5 cm (s)", "{:.2f}"),
    ("pos_rms_ss_m", "pos. RMS, steady (m)", "{:.4f}"),
    ("vel_rms_ss", "vel. err. RMS", "{:.3f}"),
    ("thrust_tv_per_s_after_10s", "thrust TV after 10 s (N/s)", "{:.1f}"),
    ("chatter_ratio", "chatter ratio", "{:.1f}"),
)

_EXTENSION_RUNS = {
    "current": "line, 0.3 m/s cross current",
    "fault_naive": "line, T3 failed at 30 s, pseudo-inverse clipped",
    "fault_aware": "line, T3 failed at 30 s, constrained fault-aware",
    "t200": "BlueROV2 helix, T200 limits, constrained",
}

_CONTROLLERS = {"anitsmc": "ANITSMC", "apism": "APISM"}


def load_records(path):
    """Read the records of a ``metrics.json``.

    Parameters
    ----------
    path : str or pathlib.Path
        The file ``auvtrack reproduce`` wrote.

    Returns
    -------
    list of dict
        One record per run.

    Raises
    ------
    FileNotFoundError
        With the command that writes the file.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: run `auvtrack reproduce` first (it writes results/)")
    return json.loads(path.read_text())


def _cell(key, fmt, value):
    if value is None:
        return "never" if key.startswith("settle") else "-"
    return fmt.format(value)


def _table(head, rows):
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def paper_table(records):
    """The paper's four runs (line and helix, ANITSMC and APISM) as a Markdown table.

    Parameters
    ----------
    records : list of dict
        Metrics records (``metrics.json``) holding at least the four runs of variant ``"paper"``.

    Returns
    -------
    str
        A Markdown table, a row per run, the columns of :data:`PAPER_COLUMNS`.

    Raises
    ------
    ValueError
        If one of the four runs is missing.
    """
    rows = []
    for scenario in ("line", "helix"):
        for controller in ("anitsmc", "apism"):
            found = [m for m in records if m.get("variant") == "paper" and m["scenario"] == scenario
                     and m["controller"] == controller]
            if not found:
                raise ValueError(f"no paper run {scenario}/{controller} in the records: run `auvtrack reproduce`")
            m = found[0]
            rows.append([scenario, _CONTROLLERS[controller]] + [_cell(k, f, m.get(k)) for k, _, f in PAPER_COLUMNS])
    return _table(["scenario", "controller"] + [h for _, h, _ in PAPER_COLUMNS], rows)


def extension_table(records):
    """The runs beyond the paper's water (currents, a thruster fault, the BlueROV2) as a table.

    Parameters
    ----------
    records : list of dict
        Metrics records; those of the extension runs are used, the others ignored.

    Returns
    -------
    str
        A Markdown table (empty of rows when ``reproduce`` ran with ``--paper-only``).
    """
    rows = []
    for controller in ("anitsmc", "apism"):
        for variant, label in _EXTENSION_RUNS.items():
            for m in records:
                if m.get("variant") == variant and m["controller"] == controller:
                    rows.append([label, _CONTROLLERS[controller]]
                                + [_cell(k, f, m.get(k)) for k, _, f in _EXTENSION_COLUMNS])
    return _table(["run", "controller"] + [h for _, h, _ in _EXTENSION_COLUMNS], rows)


def variants_table(records):
    """The straight line's variations: timebases and the options of the law, as a table.

    Parameters
    ----------
    records : list of dict
        Metrics records; those of the line's variants other than the extension runs are used.

    Returns
    -------
    str
        A Markdown table, the paper's runs of the line first.
    """
    skip = set(_EXTENSION_RUNS) | {"seeds"}
    rows = []
    for m in records:
        if m["scenario"] != "line" or m.get("variant") in skip or m.get("feedback", "truth") != "truth":
            continue
        rows.append([m["variant"], _CONTROLLERS.get(m["controller"], m["controller"])]
                    + [_cell(k, f, m.get(k)) for k, _, f in _VARIANT_COLUMNS])
    return _table(["variant", "controller"] + [h for _, h, _ in _VARIANT_COLUMNS], rows)


def main(argv=None):
    """Print the README's reproduction table from a ``metrics.json``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: the command line's).

    Returns
    -------
    int
        The exit status: 0, or 1 with a message when the file is missing.
    """
    return print_table(argv, "python -m auvtrack.apps.paper_table",
                       "Print the reproduction's summary table from metrics.json.", "results/metrics.json",
                       "the metrics.json auvtrack reproduce wrote", load_records,
                       lambda records, args: extension_table(records) if args.extensions else paper_table(records),
                       flags=[("--extensions", "the runs beyond the paper instead")])


if __name__ == "__main__":
    raise SystemExit(main())

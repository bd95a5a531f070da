"""The record of the studies that chose the vehicle files' points (``auvtrack tune-defaults
--write``), as the leaderboard reports it: each study's convergence, and the points that lie on a
bound of their space, with why the bound stays where it is.

The record is :data:`RECORD`, ``{vehicle: {controller: entry}}``, each entry what
``auvtrack tune`` returned of the study (its point, its validation cost against the start's, its
``convergence`` and ``at_bounds``), and ``kept`` when the re-tune was worse than the point it
would have replaced, which then stayed.
"""

import json
from pathlib import Path

__all__ = ["RECORD", "load_record", "bound_note", "tuning_markdown", "BOUND_NOTES"]

#: The published record, beside the benchmark's published rows.
RECORD = Path(__file__).resolve().parent / "published" / "tuning.json"

#: Why a bound stays where it is, by parameter and side (``"low"`` or ``"high"``).
BOUND_NOTES = {
    ("bandwidth", "high"): "8 rad/s, widened from 3 this round and not further: the rule places the error poles "
                           "on the rigid-body model at the 10 ms step (w Ts = 0.08), which neglects the thrusters' "
                           "response and limits that a faster design meets; the cost, which charges the thrust "
                           "variation lightly, would push any bound on tracking gain (see the rankings under other "
                           "weightings)",
    ("K1_scale", "high"): "widened from 3 to 10 this round and not further: at ten times the paper's K1, with the "
                          "terminal term and the boundary layer near their bottoms, the law is already a high-gain "
                          "linear surface, the baselines' kind of controller, not the paper's",
    ("K2_scale", "low"): "widened from 0.1 to 0.01 this round: the surface's integral term nearly off (K2 = 0, "
                         "which the law allows, is its limit; the log scale stops short of it)",
    ("K2_scale", "high"): "K2 is capped at K1^2/4 (the law's condition for a real surface), which it reaches on "
                          "some axes: a larger scale changes those axes nothing",
    ("K3_scale", "low"): "widened from 0.2 to 0.02 this round: the terminal term nearly off",
    ("sigma_scale", "low"): "widened from 0.1 to 0.02 this round: the boundary layer of tau2 nearly gone",
    ("chi_scale", "low"): "widened from 0.05 to 0.005 this round: adaptation nearly off (chi = 0, the law's own "
                          "limit, switches the robust term's adaptation off)",
    ("perturbation", "low"): "widened from 0.02 to 0.002 this round: the twisting terms nearly off, super-twisting "
                             "reduced to its linear surface's feedback",
    ("Kd_scale", "high"): "widened from 10 to 30 this round",
    ("Kp_scale", "high"): "widened from 10 to 30 this round",
    ("Ki_scale", "high"): "widened from 5 to 20 this round",
    ("K_scale", "high"): "widened from 10 to 30 this round",
    ("phi_scale", "low"): "widened from 0.1 to 0.02 this round: the boundary layer nearly a switching law",
}


def load_record(path=RECORD):
    """The studies' record (``{}`` when there is none yet).

    Parameters
    ----------
    path : str or Path, optional
    """
    path = Path(path)
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not the tuning record auvtrack tune-defaults --write writes ({exc})") from None


def bound_note(flag):
    """Why a bound stays: :data:`BOUND_NOTES` of a flag ``"parameter=side"``.

    Parameters
    ----------
    flag : str
        An entry of ``at_bounds`` (``"bandwidth=high"``).
    """
    name, side = flag.split("=")
    return BOUND_NOTES.get((name, side), "on a bound the law does not fix; the cost's optimum may lie beyond it")


def tuning_markdown(record):
    """The leaderboard's section on the tuning: a row per study, and the bound flags explained.

    Parameters
    ----------
    record : dict
        :func:`load_record`'s.

    Returns
    -------
    str
    """
    if not record:
        return ""
    lines = ["## Tuning: convergence and bounds", "",
             "Each study of `auvtrack tune-defaults` (the vehicle files' points): the trial of the chosen point, "
             "the trials flown and the budget (grown while unconverged), whether the stopping rule was met, the "
             "validation cost (the draws that chose it: biased low) against the start's, and the parameters on a "
             "bound of the space. The best-so-far curves are `convergence.png`.", "",
             "| vehicle | controller | chosen trial | trials (budget) | converged | validation cost (start) "
             "| on a bound |", "|---|---|---:|---|---|---|---|"]
    flags = {}
    for vehicle, studies in record.items():
        for controller, r in studies.items():
            c = r["convergence"]
            budget = f"{c['budget']}" + (f", grown from {c['first_budget']}" if c["grew"] else "")
            bounds = ", ".join(r["at_bounds"]) or "—"
            kept = " (re-tune worse: the earlier point kept)" if r.get("kept") else ""
            lines.append(f"| {vehicle} | {controller} | {r['trial'] + 1} | {c['trials']} ({budget}) | "
                         f"{'yes' if c['converged'] else 'no'} | {r['validation_cost']:.3g} "
                         f"({r['start_validation_cost']:.3g}){kept} | {bounds} |")
            for flag in r["at_bounds"]:
                flags.setdefault(flag, []).append(f"{controller} on {vehicle}")
    if flags:
        lines += ["", "On a bound:", ""]
        lines += [f"- `{flag}` ({', '.join(who)}): {bound_note(flag)}." for flag, who in flags.items()]
    rule = next(iter(next(iter(record.values())).values()))["convergence"]["rule"]
    lines += ["", f"Budget and stopping rule: {rule}.", ""]
    return "\n".join(lines)

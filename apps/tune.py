"""``auvtrack tune``: tune one controller's gains on a spec's training draws (Optuna, TPE, the
study in ``DIR/study.db``) and write ``DIR/best.toml``.
"""

from ..experiments.benchmark.tuning import TUNE_SPECS, tune, validation_summary

__all__ = ["run_tune"]


def run_tune(spec, controller, trials, out, workers=None, example=False, candidates=1):
    """The command: print a vehicle's tuning spec (``example``), or tune and print the validation result; return 0."""
    if example:
        if example not in TUNE_SPECS:
            raise ValueError(f"--example {example}: no tuning spec for it; there are {sorted(TUNE_SPECS)}")
        print(TUNE_SPECS[example], end="")
        return 0
    if spec is None or controller is None or out is None:
        raise ValueError("give SPEC.toml, --controller and --out (auvtrack tune --example > tune.toml for a spec)")
    print(validation_summary(tune(spec, controller, trials, out, workers=workers, candidates=candidates)))
    return 0

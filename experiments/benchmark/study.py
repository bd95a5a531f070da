"""A tuning study's storage: the Optuna study of one controller on one spec, in ``DIR/study.db``.

The study is Optuna's RDB storage in an SQLite file, in a folder kept by the output folders' rule
(:class:`~auvtrack.experiments.folders.OutputFolder`). It records the spec that made it and that
spec's digest (:func:`spec_digest`), and is continued only with the same spec: trials scored on
other draws or another cost are not one study, and ``best.toml`` would pair one spec's training
cost with the other's validation cost. A file that is not an SQLite database, or a damaged or
foreign one, is refused with what to do.
"""

import dataclasses
import hashlib

from ...blocks import get_controller
from ..folders import OutputFolder

__all__ = ["open_study", "spec_digest", "STUDY_FOLDER"]

#: What a study's folder is, for the output folders' refusal.
STUDY_FOLDER = "a tuning study's folder"
#: The first bytes of every SQLite 3 database file (its header, sqlite.org/fileformat.html).
_SQLITE_HEADER = b"SQLite format 3\x00"


def spec_digest(spec):
    """SHA-256 (hex, 16 digits) of a :class:`~auvtrack.experiments.benchmark.TuneSpec`: what a
    study records of the spec that made it.

    Parameters
    ----------
    spec : TuneSpec
    """
    return _digest_of(_spec_toml(spec))


def _digest_of(text):
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def open_study(spec, controller, out):
    """The Optuna study of ``controller`` on ``spec`` in ``out/study.db``: new, or the one there
    continued; ``(study, trials completed)``.

    ``out`` follows the output folders' rule (:class:`~auvtrack.experiments.folders.OutputFolder`).
    The study records the digest of its spec (:func:`spec_digest`, a user attribute, as it
    records the spec itself) and is continued only with that spec: trials scored on other draws
    or another cost are not one study.

    Parameters
    ----------
    spec : TuneSpec
    controller : str
    out : str, Path or OutputFolder
        The study's folder.

    Raises
    ------
    ValueError
        Naming the file and what to do: ``out`` holds what auvtrack did not write; ``study.db``
        is not an SQLite database or is damaged; it holds another study; or it holds this
        study as made by another spec (the digests are given).
    """
    import optuna
    import sqlalchemy.exc

    folder = out if isinstance(out, OutputFolder) else OutputFolder(out, "tune", what=STUDY_FOLDER)
    path = folder / "study.db"
    redo = "move it away (or delete it to start the study again), or give another --out"
    if path.exists():
        try:
            with open(path, "rb") as fh:
                head = fh.read(len(_SQLITE_HEADER))
        except OSError as exc:
            raise ValueError(f"{path}: cannot read it ({exc.strerror}); {redo}") from None
        if head and head != _SQLITE_HEADER:
            raise ValueError(f"{path} is not an SQLite database (it starts {head[:8]!r}), so not a study of "
                             f"auvtrack tune: {redo}")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{path.resolve()}"
    name, digest = f"{spec.name}:{controller}", spec_digest(spec)
    try:
        existing = optuna.study.get_all_study_names(storage) if path.exists() else []
        if existing and name not in existing:
            raise ValueError(f"{path} holds the study {existing}, not {name!r}: tune another controller or spec into "
                             "another folder")
        study = optuna.load_study(study_name=name, storage=storage) if existing else None
        if study is not None:
            held = study.user_attrs.get("spec_digest") or _digest_of(str(study.user_attrs.get("spec", "")))
            if held != digest:
                raise ValueError(f"{path} holds the study {name!r} made by another spec (digest {held}; this spec's "
                                 f"is {digest}): its trials were scored on other draws or another cost, and one study "
                                 "cannot mix the two; give another --out, or this spec another name, to start a "
                                 "study of it")
        done = 0 if study is None else sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
        # a resumed study seeds its sampler past the trials it has, so it does not propose them again
        sampler = optuna.samplers.TPESampler(seed=spec.sampler_seed + done)
        study = optuna.create_study(study_name=name, storage=storage, sampler=sampler, direction="minimize",
                                    load_if_exists=True)
        study.set_user_attr("spec", _spec_toml(spec))
        study.set_user_attr("spec_digest", digest)
        if done == 0 and not study.trials:
            study.enqueue_trial(get_controller(controller).start_point())    # the stated start
    except sqlalchemy.exc.SQLAlchemyError as exc:
        raise ValueError(f"{path} is a damaged or foreign database, not a study auvtrack tune can continue "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0]}); {redo}") from None
    return study, done


def _spec_toml(spec):
    return repr(dataclasses.asdict(spec))     # the study's own record of what it was tuned on

"""A pytest plugin: python-control's own tests, with ``auvtrack.simulate`` in place of
``control.input_output_response``.

Run (``.ci/run`` does, once per method)::

    PYTHONPATH=tests/conformance python -m pytest -p auvtrack_conformance --auvtrack-method stepper \\
        --pyargs control.tests.nlsys_test control.tests.iosys_test control.tests.interconnect_test \\
        control.tests.timeresp_test control.tests.trdata_test

Every call of ``input_output_response`` in those tests runs ``simulate(..., method=M)`` for a
sampled system (M the chosen method) and ``method="solve_ivp"`` for a continuous one, and
returns its answer to the test, whose own assertions then judge it. A sampled call is also
computed by python-control and compared: equal to 1e-12, and counted when bitwise equal. The
counts are printed at the end and written with ``--auvtrack-report FILE`` (JSON).
"""

import json

import numpy as np

_STATS = {"calls": 0, "sampled": 0, "continuous": 0, "bitwise": 0, "within_1e-12": 0, "differ": 0,
          "refused": 0, "both_raised": 0}
_DIFFERS = []


def pytest_addoption(parser):
    group = parser.getgroup("auvtrack")
    group.addoption("--auvtrack-method", default=None, choices=["stepper", "fused", "compiled", "auto"],
                    help="run python-control's tests with auvtrack.simulate(method=...) substituted")
    group.addoption("--auvtrack-report", default=None, help="write the conformance counts to this JSON file")


def _compare(ours, ref):
    pairs = [("outputs", ours.outputs, ref.outputs), ("states", ours.states, ref.states)]
    worst, bitwise = 0.0, True
    for _, a, b in pairs:
        if b is None or a is None or np.size(b) == 0:
            continue
        a, b = np.asarray(a, float), np.asarray(b, float)
        if a.shape != b.shape:
            return np.inf, False
        bitwise &= bool(np.array_equal(a, b, equal_nan=True))
        both_nan = np.isnan(a) & np.isnan(b)
        d = np.abs(np.where(both_nan, 0.0, a - b))
        worst = max(worst, float(np.nanmax(d)) if d.size else 0.0)
    return worst, bitwise


def pytest_configure(config):
    method = config.getoption("--auvtrack-method")
    if method is None:
        return
    import sys

    import control

    import auvtrack

    nlsys_module = sys.modules["control.nlsys"]          # control.nlsys is the function that shadows it
    original = nlsys_module.input_output_response

    def substitute(sys, *args, **kwargs):
        _STATS["calls"] += 1
        kw = dict(kwargs)
        if "method" in kw:                               # python-control's alias of solve_ivp_method
            kw["solve_ivp_method"] = kw.pop("method")
        systems = sys if isinstance(sys, (list, tuple)) else [sys]
        sampled = all(isinstance(s, control.NonlinearIOSystem) and control.isdtime(s, strict=True) for s in systems)
        _STATS["sampled" if sampled else "continuous"] += 1
        try:
            ours = auvtrack.simulate(sys, *args, method=method if sampled else "solve_ivp", **kw)
        except Exception as exc:
            try:
                original(sys, *args, **kwargs)
            except Exception:
                _STATS["both_raised"] += 1
                raise exc from None
            _STATS["refused"] += 1
            raise
        if sampled:
            ref = original(sys, *args, **kwargs)
            for o, r in zip(ours if isinstance(ours, list) else [ours], ref if isinstance(ref, list) else [ref],
                            strict=False):
                worst, bitwise = _compare(o, r)
                if bitwise:
                    _STATS["bitwise"] += 1
                elif worst <= 1e-12:
                    _STATS["within_1e-12"] += 1
                else:
                    _STATS["differ"] += 1
                    _DIFFERS.append(f"{getattr(o, 'sysname', '?')}: {worst:g}")
        return ours

    control.input_output_response = substitute
    nlsys_module.input_output_response = substitute
    config._auvtrack_method = method


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    method = getattr(config, "_auvtrack_method", None)
    if method is None:
        return
    outcomes = {k: len(terminalreporter.stats.get(k, [])) for k in ("passed", "failed", "skipped", "xfailed", "error")}
    report = {"method": method, "tests": outcomes, "calls": dict(_STATS), "differ": _DIFFERS[:20]}
    terminalreporter.write_sep("=", f"auvtrack conformance, method={method}")
    terminalreporter.write_line(json.dumps(report))
    path = config.getoption("--auvtrack-report")
    if path:
        with open(path, "w") as fh:
            json.dump(report, fh, indent=2)

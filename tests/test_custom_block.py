"""A user's block with a kernel, written the documented way (auvtrack.core.block), against the
analytic answer and the Python paths; each rule a kernel can break, refused by name."""

import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import control as ct
import numpy as np
import pytest

from auvtrack.core import KernelRuleError, kernel_block, signal_labels
from auvtrack.core.jit import JIT_ENABLED, njit
from auvtrack.sim import missing_kernels, simulate

ROOT = Path(__file__).resolve().parent.parent
Ts = 0.01


class LagParams(NamedTuple):
    a: float                  # 1 - exp(-Ts / T)


class LimitParams(NamedTuple):
    gain: float
    limit: np.ndarray         # (2,) symmetric bound of each output


@njit
def lag_output(t, x, u, p):
    return x.copy()


@njit
def lag_update(t, x, u, p):
    return x + p.a * (u - x)


@njit
def limit_output(t, x, u, p):
    y = np.empty(u.size)
    for i in range(u.size):
        y[i] = min(max(p.gain * u[i], -p.limit[i]), p.limit[i])
    return y


@njit
def three_arguments(t, x, u):
    return x.copy()


def not_compiled(t, x, u, p):
    return x.copy()


def _lag(T=0.05, name="lag"):
    return kernel_block(lag_output, lag_update, LagParams(1.0 - np.exp(-Ts / T)), inputs=signal_labels("w", 2),
                        outputs=signal_labels("y", 2), states=signal_labels("x", 2), dt=Ts, name=name,
                        direct_feedthrough=False)


def test_the_blocks_python_path_calls_its_kernels_and_matches_the_analytic_lag():
    lag = _lag()
    assert lag.kernel.output is lag_output and lag.kernel.update is lag_update and not lag.direct_feedthrough
    T = np.arange(0, 1.0 + Ts / 2, Ts)
    U = np.vstack((np.ones_like(T), -2 * np.ones_like(T)))
    resp = ct.input_output_response(lag, T, U, [0.0, 0.0])
    a = lag.kernel.params.a
    k = np.arange(T.size)
    np.testing.assert_allclose(resp.outputs, np.outer([1.0, -2.0], 1 - (1 - a) ** k), rtol=1e-12, atol=1e-15)


@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
def test_a_custom_block_runs_compiled_to_the_bit_of_fused_and_python_control():
    lag = _lag()
    limit = kernel_block(limit_output, None, LimitParams(3.0, np.array([0.5, 2.0])), inputs=signal_labels("y", 2),
                         outputs=signal_labels("z", 2), dt=Ts, name="limit", direct_feedthrough=True,
                         finite_input="input y")
    loop = ct.interconnect([lag, limit], inplist=signal_labels("w", 2), outlist=signal_labels("z", 2),
                           name="custom")
    T = np.arange(0, 2.0 + Ts / 2, Ts)
    U = np.vstack((np.sin(3 * T), np.cos(2 * T)))
    c = simulate(loop, T, U, np.zeros(2), method="compiled")
    assert c.method == "compiled" and c.replayed_from is None
    f = simulate(loop, T, U, np.zeros(2), method="fused")
    a = ct.input_output_response(loop, T, U, np.zeros(2))
    for other in (f, a):
        np.testing.assert_array_equal(c.states, other.states)
        np.testing.assert_array_equal(c.outputs, other.outputs)
    assert np.abs(c.outputs[0]).max() == 0.5                     # the limit bites: the kernel ran


def test_a_non_finite_input_is_refused_by_the_python_path_with_the_blocks_name():
    limit = kernel_block(limit_output, None, LimitParams(1.0, np.ones(2)), inputs=2, outputs=2, dt=Ts,
                         name="limit", direct_feedthrough=True, finite_input="input y")
    with pytest.raises(ValueError, match=r"block 'limit': input y is not finite at index \[1\]"):
        limit.output(0.0, [], [0.0, np.nan])


def _build(**changes):
    spec = dict(output=lag_output, update=lag_update, params=LagParams(0.1), inputs=1, outputs=1, states=1, dt=Ts,
                name="mine", direct_feedthrough=False)
    spec.update(changes)
    return kernel_block(spec.pop("output"), spec.pop("update"), spec.pop("params"), **spec)


@pytest.mark.parametrize("changes,rule,words", [
    ({"output": three_arguments}, 1, "must take exactly \\(t, x, u, params\\)"),
    ({"update": None}, 1, "a block with states needs an update kernel"),
    ({"states": 0}, 1, "only a block with states has one"),
    ({"dt": 0}, 1, "a block with states is sampled"),
    ({"params": {"a": 0.1}}, 5, "params must be a typing.NamedTuple"),
    ({"params": (0.1,)}, 5, "params must be a typing.NamedTuple"),
    ({"params": LimitParams(1.0, [1.0, 2.0])}, 5, "params.limit is a list"),
    ({"params": LimitParams(1.0, np.array(["a", "b"]))}, 5, "params.limit is an array of <U1"),
    ({"output": limit_output, "update": None, "states": 0, "params": LimitParams(1.0, np.ones(1))}, 6,
     "reads its input u, but direct_feedthrough=False"),
])
def test_a_kernel_that_breaks_a_rule_is_refused_with_the_rule_named(changes, rule, words):
    with pytest.raises(KernelRuleError, match=rf"block 'mine': rule {rule} of a kernel .*{words}"):
        _build(**changes)


@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
def test_a_kernel_that_is_not_compiled_or_is_a_closure_is_refused_with_the_rule_named():
    with pytest.raises(KernelRuleError, match=r"rule 2 of a kernel .*'not_compiled' is not compiled: decorate it "
                                              r"with @auvtrack.core.jit.njit"):
        _build(output=not_compiled)

    @njit
    def local_output(t, x, u, p):
        return x.copy()

    with pytest.raises(KernelRuleError, match=r"rule 3 of a kernel .*is defined inside a function: define it at "
                                              r"module level"):
        _build(output=local_output)


@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
def test_params_of_a_class_of_main_are_refused_by_the_compiled_loop_with_the_reason():
    # numba cannot cache a loop keyed on a class of __main__: every run would compile it again
    MainParams = NamedTuple("MainParams", [("a", float)])   # noqa: UP014 (a plain qualname, as at a module's top)
    MainParams.__module__ = "__main__"
    block = _build(params=MainParams(0.1))
    why = missing_kernels(block)
    assert len(why) == 1 and "kernel params of a class defined in __main__ (MainParams)" in why[0]
    T = np.arange(0, 0.05, Ts)
    auto = simulate(block, T, np.ones_like(T), [0.0])
    assert auto.method == "fused" and "class defined in __main__" in auto.method_note


def test_a_continuous_block_without_states_has_the_same_output_and_no_kernel():
    p = LimitParams(2.0, np.array([1.0, 1.0]))
    cont = kernel_block(limit_output, None, p, inputs=2, outputs=2, dt=0, name="limit", direct_feedthrough=True)
    sampled = kernel_block(limit_output, None, p, inputs=2, outputs=2, dt=Ts, name="limit", direct_feedthrough=True)
    assert cont.kernel is None and cont.isctime() and sampled.kernel is not None
    np.testing.assert_array_equal(cont.output(0.0, [], [0.2, -0.7]), [0.4, -1.0])
    np.testing.assert_array_equal(sampled.output(0.0, [], [0.2, -0.7]), [0.4, -1.0])


_USER_MODULE = '''
from typing import NamedTuple
import numpy as np
from auvtrack.core.jit import njit

class GainParams(NamedTuple):
    gain: float

@njit
def gain_output(t, x, u, p):
    return {expression}
'''

_SCRIPT = '''
import numpy as np
from auvtrack.core import kernel_block
from auvtrack.sim import missing_kernels, simulate
from userkernel import GainParams, gain_output

block = kernel_block(gain_output, None, GainParams(2.0), inputs=1, outputs=1, dt=0.01, name="gain",
                     direct_feedthrough=True)
T = np.arange(0, 0.05, 0.01)
c = simulate(block, T, np.ones_like(T), method="compiled")
f = simulate(block, T, np.ones_like(T), method="fused")
assert c.method == "compiled"
print(np.ravel(c.outputs)[0], np.ravel(f.outputs)[0])
'''


@pytest.mark.slow
@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
def test_a_changed_user_kernel_is_never_run_from_a_stale_compiled_loop(tmp_path):
    # the compiled loop file imports the user's kernel by name: its cache must follow the
    # kernel's source, not only auvtrack's
    (tmp_path / "run.py").write_text(_SCRIPT)
    env = {**os.environ, "AUVTRACK_CACHE_DIR": str(tmp_path / "loops"), "PYTHONPATH": str(tmp_path)}
    seen = []
    for expression in ("p.gain * u", "p.gain * u + 1.25"):
        (tmp_path / "userkernel.py").write_text(_USER_MODULE.format(expression=expression))
        out = subprocess.run([sys.executable, str(tmp_path / "run.py")], capture_output=True, text=True, env=env,
                             cwd=tmp_path, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        seen.append([float(v) for v in out.stdout.split()])
    assert seen == [[2.0, 2.0], [3.25, 3.25]]


@pytest.mark.slow
@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or NUMBA_DISABLE_JIT is set")
def test_the_custom_block_tutorial_runs_compiled_bit_equal_to_fused(tmp_path):
    # the tutorial asserts compiled == fused itself, and writes its figure
    env = {**os.environ, "AUVTRACK_TUTORIAL_OUTPUT": str(tmp_path)}
    out = subprocess.run([sys.executable, "docs/tutorials/custom_block.py"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "compiled == fused, to the bit" in out.stdout
    assert (tmp_path / "custom_block.png").stat().st_size > 10_000

"""The README's Python examples run, and print what they claim (closed-form agreement)."""

import contextlib
import io
import pathlib
import re

import pytest

README = pathlib.Path(__file__).parent.parent / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def is_fit_example(block):
    # the inverse-fitting examples take a minute: they run in the slow tier
    return "inverse" in block


def test_readme_python_examples_run():
    blocks = [b for b in python_blocks() if not is_fit_example(b)]
    assert len(blocks) >= 2
    ns = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:  # later blocks may use names from earlier ones, as a reader would
            exec(compile(block, str(README), "exec"), ns)
    status, a_fe, a_exact = out.getvalue().split()[:3]
    assert status == "converged"
    assert abs(float(a_fe) / float(a_exact) - 1) < 1e-3
    # the example of "Linear solvers": the default backend on a 64×8 mesh, closed form at
    # 3e-3, and (where the backend reveals the inertia) a stable path: no negative eigenvalue
    from jaxgrow.solvers.backends import default_linear_solver

    name = default_linear_solver()[0]
    line = [s for s in out.getvalue().splitlines() if s.startswith(f"{name.upper()}:")]
    assert len(line) == 1
    a_fe, a_exact = line[0].split()[1:]
    assert abs(float(a_fe) / float(a_exact) - 1) < 3e-3
    neg = [s for s in out.getvalue().splitlines() if s.startswith("negative Hessian")][0]
    if name == "pardiso":
        assert neg.endswith("[0, 0, 0, 0, 0, 0]"), neg
    states = ns["states"]
    assert (states.status == 0).all()


def test_readme_has_two_setup_commands_matching_ci():
    """The README's test command is what .ci/run runs: its venv and install steps, each a
    line of its own (so that a failed install stops CI), and pytest with the same arguments
    as the default tier."""
    text = README.read_text()
    sh = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    setup = [b.strip() for b in sh[:2]]
    assert setup[0].startswith("python3 -m venv .venv") and "jaxgrow paper --quick" in setup[0]
    ci = (README.parent / ".ci" / "run").read_text()
    venv, install, test = setup[1].split(" && ")
    lines = [ln.strip() for ln in ci.splitlines()]
    assert venv in lines
    assert any(ln.endswith(install) and "&&" not in ln for ln in lines)
    assert test.startswith(".venv/bin/python -m pytest") and ".venv/bin/python -m pytest" in ci
    args = test.removeprefix(".venv/bin/python -m pytest").strip()
    assert re.search(rf"^run_tier default \d+ {re.escape(args)}$", ci, flags=re.M)


@pytest.mark.slow
def test_readme_inverse_example_runs_and_recovers_the_field():
    blocks = [b for b in python_blocks() if is_fit_example(b)]
    assert blocks
    ns = {}
    with contextlib.redirect_stdout(io.StringIO()):
        for block in blocks:
            exec(compile(block, str(README), "exec"), ns)
    res, truth = ns["res"], ns["truth"]
    # the example's own claim: each coefficient within 2σ of the truth
    for name, t in truth.items():
        assert abs(res.value[name] - t) < 2 * res.sigma[name], name

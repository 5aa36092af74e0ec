"""The README's Python examples run, and print what they claim (closed-form agreement)."""

import contextlib
import io
import pathlib
import re

README = pathlib.Path(__file__).parent.parent / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_python_examples_run():
    blocks = python_blocks()
    assert len(blocks) >= 2
    ns = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:  # later blocks may use names from earlier ones, as a reader would
            exec(compile(block, str(README), "exec"), ns)
    status, a_fe, a_exact = out.getvalue().split()[:3]
    assert status == "converged"
    assert abs(float(a_fe) / float(a_exact) - 1) < 1e-3
    states = ns["states"]
    assert (states.status == 0).all()


def test_readme_has_two_setup_commands_matching_ci():
    text = README.read_text()
    sh = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    setup = [b.strip() for b in sh[:2]]
    assert setup[0].startswith("python3 -m venv .venv") and "jaxgrow paper --quick" in setup[0]
    ci = (README.parent / ".ci" / "run").read_text()
    assert setup[1] in ci

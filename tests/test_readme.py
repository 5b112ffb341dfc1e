"""The README's Python example runs and prints believable numbers (issue 2, Interface)."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_swims_one_fish():
    """Issue 2 Interface: the README example swims one fish and prints its speed and a
    Strouhal number inside the cruising band 0.2–0.4 (Taylor, Nudds & Thomas 2003, Nature 425:707)."""
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    m = re.search(r"speed ([0-9.]+) BL/s, Strouhal ([0-9.]+)", out.getvalue())
    assert m, out.getvalue()
    assert 1.5 <= float(m.group(1)) <= 4.0
    assert 0.2 <= float(m.group(2)) <= 0.4


def test_readme_test_command_is_what_ci_runs():
    """Two commands: .ci/run calls the README's test command."""
    ci = (README.parent / ".ci" / "run").read_text()
    command = re.search(r"Run the tests.*?```sh\n(.*?)\n```", README.read_text(), re.S).group(1).strip()
    assert command.replace("pip install", "python -m pip install") in ci

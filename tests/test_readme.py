"""The README's Python example runs as written, and its quick start stays two commands."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parent.parent / "README.md"


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_python_example_runs(tmp_path, monkeypatch):
    (code,) = _blocks("python")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    out = tmp_path / "konnichiwa.mp4"
    assert out.is_file() and out.stat().st_size > 0
    from lipgl.video import probe

    info = probe(out)
    assert info["frames"] == namespace["track"].T
    first = namespace["first"]
    assert first.shape == (512, 512, 3) and first.dtype == np.uint8


def test_quick_start_is_two_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```sh\n(.*?)```", quick, flags=re.S)
    assert len(commands) == 2
    assert all(len(c.strip().splitlines()) == 1 for c in commands)
    assert "lipgl demo" in commands[0] and "pytest" in commands[1]
    # CI runs exactly the README's test command.
    ci = (README.parent / ".ci" / "run").read_text()
    assert commands[1].strip() in ci

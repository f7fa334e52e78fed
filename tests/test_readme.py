"""Every shell and Python block of README.md runs as written, in order, in one shell.

The blocks are taken from the README itself (fenced ```bash and ```python blocks), after its
two set-up commands (the section "Fresh machine", not re-run: the venv they make is the one
the tests run in). They run in one ``bash`` session, as a reader pastes them, from a fresh
directory that holds the repository's ``.venv``, ``examples/``, ``benchmarks/`` and ``src/``
(links: the bundled data live in ``src/pillarflow/data``), and
with a PATH that does not hold the venv: ``python`` and ``pillarflow`` must come from the
README's own activation line. Python blocks are fed to that shell's ``python``.

Commands too slow for a test run in a reduced form, each substitution listed here (a README
line matching none of these runs unchanged):

=================================================  ==========================================
README command (regular expression)                runs as / why
=================================================  ==========================================
``pillarflow reproduce ...``                       ``pillarflow reproduce --help``: the quick
                                                   campaign takes minutes; it is run by
                                                   ``tests/cli/test_reproduce.py``
``pillarflow dem run ...``                         ``pillarflow dem run --help``: a DEM cell
                                                   takes hours (``tests/dem`` runs tiny ones)
``.venv/bin/python benchmarks/<name>.py ...``      ``... --help``: benchmarks take minutes
``pillarflow simulate terrain ...``                the same with ``--t-end-s 20`` appended:
                                                   the avalanche runs 20 s of its ~120 s
``pillarflow ensemble ...``                        ``pillarflow ensemble --help``: hundreds of
                                                   members on a terrain case and a reproduce
                                                   run's ``fits.json``
                                                   (``tests/unit/ensemble`` runs small ones)
``pillarflow design ... --posterior FILE ...``     ``pillarflow design --help``: needs a
                                                   reproduce run's ``fits.json``
=================================================  ==========================================

A command continued over several lines (trailing backslash) is one line for these rules.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SETUP_SECTION = "Fresh machine"

SUBSTITUTIONS: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"^(\s*)pillarflow reproduce\b.*$"), r"\1pillarflow reproduce --help >/dev/null"),
    (re.compile(r"^(\s*)pillarflow dem run\b.*$"), r"\1pillarflow dem run --help >/dev/null"),
    (re.compile(r"^(\s*)(\.venv/bin/python benchmarks/\w+\.py)\b.*$"), r"\1\2 --help >/dev/null"),
    (re.compile(r"^(\s*pillarflow simulate terrain\b.*?)\s*(#.*)?$"), r"\1 --t-end-s 20"),
    (re.compile(r"^(\s*)pillarflow ensemble\b.*$"), r"\1pillarflow ensemble --help >/dev/null"),
    (re.compile(r"^(\s*)pillarflow design\b.*--posterior\b.*$"),
     r"\1pillarflow design --help >/dev/null"),
)


def readme_blocks(text: str) -> list[tuple[str, str, str]]:
    """(section heading, language, code) of every fenced block, in order."""
    blocks, section = [], ""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            section = line.lstrip("#").strip()
        m = re.match(r"^```(\w*)\s*$", line)
        if m:
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            blocks.append((section, m.group(1), "\n".join(lines[i + 1:j])))
            i = j
        i += 1
    return blocks


def _logical_lines(code: str) -> list[str]:
    """Lines with backslash continuations joined (one command per line)."""
    out: list[str] = []
    pending = ""
    for line in code.splitlines():
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        out.append(pending + line)
        pending = ""
    if pending:
        out.append(pending)
    return out


def substitute(line: str) -> str:
    for pattern, repl in SUBSTITUTIONS:
        if pattern.match(line):
            return pattern.sub(repl, line)
    return line


def readme_script(text: str) -> tuple[str, int]:
    """The bash script of the README's blocks after the set-up; and how many blocks."""
    parts = ["set -euo pipefail"]
    n = 0
    for k, (section, lang, code) in enumerate(readme_blocks(text)):
        if section.startswith(SETUP_SECTION) or lang not in ("bash", "python"):
            continue
        n += 1
        title = re.sub(r"[^\w ,.:-]", "", section.split("(")[0]).strip()
        parts.append(f"echo '--- README block {k} ({title})' >&2")
        if lang == "bash":
            parts += [substitute(line) for line in _logical_lines(code)]
        else:
            parts += ["python - <<'PILLARFLOW_README_EOF'", code, "PILLARFLOW_README_EOF"]
    return "\n".join(parts) + "\n", n


def test_script_is_built_from_the_readme():
    script, n = readme_script(README.read_text(encoding="utf-8"))
    assert n >= 6
    assert ". .venv/bin/activate" in script  # the README activates the venv before use
    assert "pip install" not in script  # the set-up commands are not re-run
    assert "pillarflow process examples/scale_records/" in script
    for name in ("steady_forest", "forest_design", "virtual_lab_run"):
        assert f"python examples/{name}.py" in script, name


@pytest.mark.skipif(not (ROOT / ".venv" / "bin" / "activate").is_file(),
                    reason="the README's venv (.venv at the repository root) is not here")
@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_readme_runs_as_written(tmp_path):
    script, _ = readme_script(README.read_text(encoding="utf-8"))
    for name in (".venv", "examples", "benchmarks", "src"):
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / "readme.sh").write_text(script)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if ".venv" not in p and p)
    env.setdefault("MPLBACKEND", "Agg")
    res = subprocess.run(["bash", "readme.sh"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-4000:]
    assert "Traceback" not in res.stderr
    # what the blocks wrote, where the README says they write it
    for name in ("table.csv", "fig3a.png", "tidy.csv", "run.nc", "M.csv", "steady_forest.png"):
        assert (tmp_path / name).is_file(), name


def _claims(code: str) -> list[tuple[str, list[str]]]:
    """(expression, the values its comment claims) for lines ``expr   # v1, v2 unit, ...``."""
    out = []
    for line in code.splitlines():
        expr, sep, comment = line.partition("#")
        if not sep or "=" in expr.replace("==", "") or not expr.strip():
            continue
        vals = [v.strip().split()[0] for v in comment.split(",") if v.strip()]
        if vals and all(re.fullmatch(r"-?[0-9.]+(e-?[0-9]+)?|'[^']*'", v) for v in vals):
            out.append((expr.strip(), vals))
    return out


def test_quick_start_prints_what_its_comments_claim():
    import pillarflow as pf

    blocks = [code for _, lang, code in readme_blocks(README.read_text(encoding="utf-8"))
              if lang == "python"]
    checked = 0
    for code in blocks:
        ns: dict = {"pf": pf}
        exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - the README's own code
        for expr, claimed in _claims(code):
            got = eval(expr, ns)  # noqa: S307
            got = got if isinstance(got, tuple) else (got,)
            assert len(got) == len(claimed), expr
            for value, text in zip(got, claimed, strict=True):
                if text.startswith("'"):
                    assert str(value) == text.strip("'"), (expr, value, text)
                else:  # as many significant digits as the README prints
                    digits = len(text.replace("-", "").replace(".", "").lstrip("0"))
                    assert float(f"{float(value):.{digits}g}") == float(text), (expr, value)
                checked += 1
    assert checked >= 4

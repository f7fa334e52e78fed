"""Every shell and Python block of README.md runs as written, in order, in one shell.

The blocks are taken from the README itself (fenced ```bash and ```python blocks) and run
**unaltered**: a block's code is pasted into one ``bash`` session as a reader would paste it
(Python blocks are fed to that shell's ``python``), from a fresh directory that holds the
repository's ``.venv``, ``examples/``, ``benchmarks/`` and ``src/`` (links: the bundled data
live in ``src/pillarflow/data``), with a PATH that does not hold the venv — ``python`` and
``pillarflow`` must come from the README's own activation line.

A block may carry a marker, an HTML comment on the line before its fence (invisible on the
rendered page), that says why it is not run by default:

``<!-- readme-test: not run (REASON) -->``
    never run here: the install that made the venv this test runs in, and the test command
    that runs this very test;
``<!-- readme-test: slow (COST) -->``
    run only when ``PILLARFLOW_README_SLOW=1`` (the full campaign, the 500-member ensemble,
    a DEM cell, every benchmark); COST states what it costs, and the README says it too.

Nothing is substituted or rewritten. A block that reads what a slow block writes must be
slow itself (:func:`test_files_named_by_the_readme_exist_or_are_made_earlier` checks that
every file a block names is shipped or written by an earlier block that runs in the same
mode), so the default run is the README as written with the slow blocks left out.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SLOW_ENV = "PILLARFLOW_README_SLOW"
RUN_SLOW = os.environ.get(SLOW_ENV, "") not in ("", "0")
MARKER = re.compile(r"^<!--\s*readme-test:\s*(slow|not run)\s*\((.+)\)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    index: int
    section: str
    lang: str
    code: str
    mark: str = ""      # "", "slow" or "not run"
    reason: str = ""


def readme_blocks(text: str) -> list[Block]:
    """Every fenced block, in order, with its section heading and its marker."""
    blocks: list[Block] = []
    section = ""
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
            k = i - 1
            while k >= 0 and not lines[k].strip():
                k -= 1
            mk = MARKER.match(lines[k].strip()) if k >= 0 else None
            blocks.append(Block(len(blocks), section, m.group(1), "\n".join(lines[i + 1:j]),
                                mk.group(1) if mk else "", mk.group(2) if mk else ""))
            i = j
        i += 1
    return blocks


def runnable(blocks: list[Block], slow: bool) -> list[Block]:
    """The shell and Python blocks that run in this mode."""
    return [b for b in blocks if b.lang in ("bash", "python") and b.mark != "not run"
            and (slow or b.mark != "slow")]


def readme_script(text: str, slow: bool = RUN_SLOW) -> tuple[str, int]:
    """The bash script of the README's blocks (unaltered) and how many blocks it runs."""
    blocks = readme_blocks(text)
    run = runnable(blocks, slow)
    parts = ["set -euo pipefail"]
    for b in blocks:
        if b.lang not in ("bash", "python"):
            continue
        title = re.sub(r"[^\w ,.:-]", "", b.section.split("(")[0]).strip()
        if b not in run:
            parts.append(f"echo '--- README block {b.index} ({title}): not run here: "
                         f"{b.mark}' >&2")
            continue
        parts.append(f"echo '--- README block {b.index} ({title})' >&2")
        if b.lang == "bash":
            parts.append(b.code)
        else:
            parts += ["python - <<'PILLARFLOW_README_EOF'", b.code, "PILLARFLOW_README_EOF"]
    return "\n".join(parts) + "\n", len(run)


def test_script_is_the_readme_unaltered():
    text = README.read_text(encoding="utf-8")
    blocks = readme_blocks(text)
    for slow in (False, True):
        script, n = readme_script(text, slow)
        assert n >= 6
        for b in runnable(blocks, slow):  # every block's code, verbatim
            assert b.code in script, b.index
    script, _ = readme_script(text, False)
    assert ". .venv/bin/activate" in script  # the README activates the venv before use
    assert "pip install" not in script  # the install is not re-run (marked "not run")
    assert "pillarflow process examples/scale_records/" in script
    for name in ("steady_forest", "forest_design", "virtual_lab_run"):
        assert f"python examples/{name}.py" in script, name


def test_markers_state_their_reason_and_cost():
    blocks = readme_blocks(README.read_text(encoding="utf-8"))
    marked = [b for b in blocks if b.mark]
    assert {b.mark for b in marked} == {"slow", "not run"}
    for b in marked:
        assert b.lang in ("bash", "python"), b.index
        if b.mark == "slow":  # a cost (minutes, hours) or the slow block it depends on
            assert re.search(r"\d+\s*(s|min|h)\b", b.reason) or "needs" in b.reason, b
    # the blocks the issue found failing as written are slow (the files they read come
    # from the main job), never rewritten
    slow_code = "\n".join(b.code for b in marked if b.mark == "slow")
    for cmd in ("pillarflow reproduce --out reproduce_out", "pillarflow fit hstop",
                "pillarflow ensemble", "--posterior reproduce_out/fits.json",
                "benchmarks/run_all.py", "pillarflow dem run"):
        assert cmd in slow_code, cmd


# ------------------------------------------------------------------ the files blocks name

#: options whose value is a file or folder a command reads
INPUT_OPTIONS = ("--case", "--posterior", "--stopping", "--dem", "--release",
                 "--forest-stems-per-ha", "--tree-diameter-cm", "--tree-diameter-m")
#: options whose value a command writes
OUTPUT_OPTIONS = ("--out", "--plot", "--scale-csv", "--runs-out")


def _commands(code: str, lang: str) -> list[list[str]]:
    if lang != "bash":
        return []
    joined = re.sub(r"\\\n", " ", code)
    out = []
    for line in joined.splitlines():
        line = line.split(" #", 1)[0].strip()
        if line and not line.startswith("#"):
            out.append(shlex.split(line))
    return out


def files_named(blocks: list[Block]) -> list[tuple[int, str, str]]:
    """(block, 'in' | 'out', path) of every file the runnable blocks' commands name."""
    names: list[tuple[int, str, str]] = []
    env: dict[str, str] = {}
    for b in blocks:
        for words in _commands(b.code, b.lang):
            words = [re.sub(r"\$(\w+)", lambda m: env.get(m.group(1), m.group(0)), w)
                     for w in words]
            if len(words) == 1 and re.fullmatch(r"\w+=\S+", words[0]):
                k, v = words[0].split("=", 1)
                env[k] = v
                continue
            values = set()
            for i, w in enumerate(words[:-1]):
                if w in INPUT_OPTIONS:
                    names.append((b.index, "in", words[i + 1]))
                    values.add(i + 1)
                elif w in OUTPUT_OPTIONS or w == ">":
                    names.append((b.index, "out", words[i + 1]))
                    values.add(i + 1)
            if words[:2] == ["pillarflow", "fit"] and len(words) > 3 \
                    and not words[3].startswith("-"):
                names.append((b.index, "in", words[3]))
            if words[:2] == ["pillarflow", "process"]:  # its positional scale records
                names += [(b.index, "in", w) for i, w in enumerate(words[2:], 2)
                          if i not in values and w.endswith(".csv")]
    return names


@pytest.mark.parametrize("slow", [False, True], ids=["default", "with-slow-blocks"])
def test_files_named_by_the_readme_exist_or_are_made_earlier(slow):
    """Issue 21: `fit hstop stop.csv`, `--case case.toml --posterior fits.json` named files
    no block made. Every input is shipped (in the repository) or written by an earlier
    block that runs in the same mode — so a slow block's outputs feed slow blocks only."""
    blocks = runnable(readme_blocks(README.read_text(encoding="utf-8")), slow)
    made: set[str] = set()
    missing = []
    for index, kind, path in files_named(blocks):
        if kind == "out":
            made.add(path.rstrip("/"))
            continue
        first = path.split("/", 1)[0]
        shipped = list(ROOT.glob(path)) if "*" in path else (ROOT / path).exists()
        if not (shipped or path in made or first in made):
            missing.append((index, path))
    assert not missing, f"files no earlier block makes and the repository lacks: {missing}"
    assert any(p.startswith("reproduce_out/") or p == "run/case.toml"
               for _, _, p in files_named(blocks)) == slow


def test_files_named_finds_what_the_issue_found():
    """The check above, on the README blocks the issue reported (it must fail on them)."""
    old = [Block(0, "fits", "bash", "pillarflow fit hstop stop.csv --json"),
           Block(1, "ens", "bash", "pillarflow ensemble --scenario terrain --case case.toml "
                 "\\\n    --posterior fits.json --members 500 --out ens --json")]
    named = files_named(old)
    assert (0, "in", "stop.csv") in named and (1, "in", "case.toml") in named
    assert (1, "in", "fits.json") in named and (1, "out", "ens") in named


# ------------------------------------------------------------------------------ the run

@pytest.mark.skipif(not (ROOT / ".venv" / "bin" / "activate").is_file(),
                    reason="the README's venv (.venv at the repository root) is not here")
@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_readme_runs_as_written(tmp_path):
    script, _ = readme_script(README.read_text(encoding="utf-8"), RUN_SLOW)
    for name in (".venv", "examples", "benchmarks", "src"):
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / "readme.sh").write_text(script)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if ".venv" not in p and p)
    env.setdefault("MPLBACKEND", "Agg")
    res = subprocess.run(["bash", "readme.sh"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=6 * 3600 if RUN_SLOW else 1200)
    assert res.returncode == 0, res.stderr[-4000:]
    assert "Traceback" not in res.stderr
    # what the blocks wrote, where the README says they write it
    made = ["table.csv", "fig3a.png", "tidy.csv", "run.nc", "M.csv", "steady_forest.png",
            "demo_run/summary.json", "run/case.toml", "design/design_map.png"]
    if RUN_SLOW:
        made += ["reproduce_out/fits.json", "quick_out/fits.json", "hstop.json",
                 "flow_fit.json", "ens/summary.json"]
    for name in made:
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

    blocks = [b.code for b in readme_blocks(README.read_text(encoding="utf-8"))
              if b.lang == "python"]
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

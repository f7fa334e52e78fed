"""Nothing a user gave is lost: outputs checked before work, atomic writes, hostile files.

Each case puts a user's file where a command might write, runs the command without
``--force`` (or with it where the rule is "not even with --force"), and checks the file's
bytes afterwards. File contents are fuzzed with hypothesis: random bytes, text in another
encoding, NUL bytes, absurd numbers — every reader must refuse them in one line.
"""

from __future__ import annotations

import shutil

import pytest
from _harness import check_outcome, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pillarflow._fs import atomic_write, atomic_write_text
from pillarflow.errors import OutputError

FUZZ = settings(max_examples=40, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
USER = b"a user's file: keep me\n"


@pytest.fixture()
def work(tmp_path, data_dir, monkeypatch):
    for name in ("r0.csv", "stop.csv", "flow.csv"):
        shutil.copy(data_dir / name, tmp_path / name)
    for name in ("mine.csv", "mine.nc", "fig.png", "thesis.tex"):
        (tmp_path / name).write_bytes(USER)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _untouched(work, *names):
    for name in names:
        assert (work / name).read_bytes() == USER, name
    assert not list(work.glob(".*.tmp*")), "temporary file left behind"


@pytest.mark.parametrize(("argv", "needle"), [
    (["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--out", "mine.csv"], "--force"),
    (["process", "r0.csv", "--out", "mine.csv"], "--force"),
    (["process", "r0.csv", "--runs-out", "mine.csv"], "--force"),
    (["process", "r0.csv", "--plot", "fig"], "fig.png"),  # savefig would write fig.png
    (["fit", "hstop", "stop.csv", "--n-boot", "0", "--plot", "fig"], "fig.png"),
    (["fit", "hstop", "stop.csv", "--n-boot", "0", "--plot", "fig.nosuchformat"], "format"),
    (["fit", "flow", "flow.csv", "--n-boot", "0", "--plot", "flow.csv", "--force"], "format"),
    (["process", "r0.csv", "--out", "o.csv", "--runs-out", "o.csv"], "same file"),
    (["process", "r0.csv", "--out", "r0.csv", "--force"], "input"),
    (["simulate", "lab", "--theta-deg", "29.5", "--out", "mine.nc", "--resume"], "--force"),
    (["simulate", "lab", "--theta-deg", "29.5", "--scale-csv", "mine.csv", "--resume"],
     "--force"),
    (["simulate", "lab", "--theta-deg", "29.5", "--out", "a.nc", "--scale-csv", "a.nc"],
     "same file"),
    (["simulate", "lab", "--theta-deg", "29.5", "--out", "nodir/x.nc"], "does not exist"),
    (["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--out", "/dev/full", "--force"],
     "regular file"),
    (["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--out", "."], "directory"),
    (["reproduce", "--quick", "--out", ".", "--force"], "not made by"),
])
def test_outputs_refused_before_work_and_nothing_lost(argv, needle, work):
    o = run_cli(argv)
    check_outcome(o, expect="refused")
    assert needle in o.err.splitlines()[-1]
    _untouched(work, "mine.csv", "mine.nc", "fig.png", "thesis.tex")
    assert not (work / "a.nc").exists() and not (work / "o.csv").exists()


def test_corrupt_checkpoint_is_one_line(work):
    (work / "run.nc.ckpt.npz").write_bytes(b"PK\x03\x04 cut by kill -9")
    o = run_cli(["simulate", "lab", "--theta-deg", "29.5", "--nx", "8", "--t-end-s", "0.1",
                 "--out", "run.nc", "--resume"])
    check_outcome(o, expect="refused")
    assert "checkpoint" in o.err and "damaged" in o.err
    assert not (work / "run.nc").exists()


def test_figure_written_under_the_name_it_really_has(work):
    o = run_cli(["fit", "hstop", "stop.csv", "--n-boot", "0", "--plot", "newfig"])
    check_outcome(o, expect="ok")
    assert (work / "newfig.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("fail_after", [0, 5, 100])
def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, fail_after):
    target = tmp_path / "table.csv"
    target.write_bytes(USER)
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("x" * fail_after)
        raise RuntimeError("killed mid-write")
    assert target.read_bytes() == USER
    assert list(tmp_path.iterdir()) == [target]
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"


def test_unwritable_directory_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match="cannot be written: No such file"):
        atomic_write_text(tmp_path / "no" / "x.csv", "x")


# ------------------------------------------------------------------ hostile file contents

contents = st.one_of(
    st.binary(max_size=300),
    st.binary(max_size=40).map(lambda b: b"chi_per_cm2,theta_deg,hstop_over_d\n" + b),
    st.text(max_size=200).map(lambda t: t.encode("utf-16")),
    st.text(max_size=200).map(lambda t: t.encode("latin-1", "replace")),
    st.lists(st.sampled_from(["0", "25", "1e300", "-1", "nan", "1e-300", "29_5", "x", "",
                              "inf", "5"]), min_size=4, max_size=12).map(
        lambda cells: ("chi_per_cm2,theta_deg,hstop_over_d,hstop_std_over_d\n" + "\n".join(
            ",".join(cells[i:i + 4]) for i in range(0, len(cells), 4)) + "\n").encode()),
    st.lists(st.sampled_from(["0", "0.5", "1e300", "-1", "nan", "1e-300", "2_0", "x", "",
                              "1", "0.7"]), min_size=4, max_size=14).map(
        lambda cells: ("# theta_deg = 29.5\ntime_s,mass_kg\n" + "\n".join(
            ",".join(cells[i:i + 2]) for i in range(0, len(cells), 2)) + "\n").encode()),
)


@FUZZ
@given(data=contents, cmd=st.sampled_from([["fit", "hstop"], ["fit", "flow"],
                                           ["fit", "scaling"], ["process"],
                                           ["dem", "calibrate", "--runs"]]))
def test_any_file_content_is_read_or_refused_in_one_line(data, cmd, tmp_path_factory):
    path = tmp_path_factory.mktemp("content") / "input.csv"
    path.write_bytes(data)
    argv = [*cmd, str(path), "--json"]
    if cmd[0] == "fit":
        argv += ["--n-boot", "0"]
    check_outcome(run_cli(argv, timeout_s=60))
    assert path.read_bytes() == data  # inputs are never rewritten


def test_nul_file_rejected_at_first_bytes(tmp_path):
    big = tmp_path / "zeros.csv"
    with open(big, "wb") as fh:  # sparse: 600 MiB of NUL bytes costs no disk
        fh.truncate(600 * 2**20)
    for cmd in (["fit", "hstop"], ["process"]):
        o = run_cli([*cmd, str(big)], timeout_s=20)
        check_outcome(o, expect="refused")
        assert "MiB" in o.err or "binary" in o.err

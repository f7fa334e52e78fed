"""``reproduce``'s directory: sealed cache records, manifest-listed deletion, the lock."""

from __future__ import annotations

import json
import os
import warnings

import pytest
from _harness import check_outcome, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pillarflow._fs import DirectoryLock
from pillarflow.errors import OutputError
from pillarflow.reproduce import cache
from pillarflow.reproduce.plan import paper_plan
from pillarflow.reproduce.run import MANIFEST, prepare_directory

RECORD = "# pillarflow scale record\n# run_id = r\ntime_s,mass_kg\n" + "".join(
    f"{0.02 * i!r},{0.001 * i!r}\n" for i in range(300))


@settings(max_examples=60, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=len(RECORD) - 1),
       flip=st.booleans())
def test_any_cut_or_changed_record_is_recomputed(cut, flip, tmp_path_factory):
    d = tmp_path_factory.mktemp("cache")
    rec = d / "r.csv"
    rec.write_text(RECORD)
    cache.seal(rec)
    assert cache.is_valid(rec)
    text = RECORD[:cut] if not flip else RECORD[:cut] + ("7" if RECORD[cut] != "7" else "8") \
        + RECORD[cut + 1:]
    rec.write_text(text)  # a kill -9 at any byte, even at a line end, or an edit
    with pytest.warns(cache.CacheWarning, match="recomputing"):
        assert not cache.is_valid(rec)
    assert not rec.exists() and not cache.seal_path(rec).exists()


def test_unsealed_record_is_not_reused(tmp_path):
    rec = tmp_path / "r.csv"
    rec.write_text(RECORD)  # complete, ends with a newline, but never sealed
    with pytest.warns(cache.CacheWarning, match="no seal"):
        assert not cache.is_valid(rec)


@pytest.fixture(scope="module")
def plans():
    return paper_plan(quick=True), paper_plan(quick=True, seed=7)


def test_force_deletes_only_what_the_previous_run_listed(tmp_path, plans):
    quick, other = plans
    out = tmp_path / "out"
    assert prepare_directory(out, quick, force=False) is False
    (out / "runs").mkdir()
    listed = out / "runs" / f"{quick.flow_runs[0].run_id}.csv"
    listed.write_text(RECORD)
    (out / "report.html").write_text("old report")
    outside = tmp_path / "outside.txt"
    outside.write_text("not the tool's")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "fig2_hstop.png").write_text("a user's figure")
    (out / "figures").symlink_to(elsewhere)  # a link out of the directory
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"] += ["../outside.txt", str(outside), "figures/fig2_hstop.png"]
    (out / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(OutputError, match="another plan"):
        prepare_directory(out, other, force=False)
    assert prepare_directory(out, other, force=True) is False
    assert not listed.exists() and not (out / "report.html").exists()
    assert outside.read_text() == "not the tool's"
    assert (elsewhere / "fig2_hstop.png").read_text() == "a user's figure"


def test_a_directory_the_tool_did_not_make_is_refused_even_with_force(tmp_path, plans):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    for force in (False, True):
        with pytest.raises(OutputError, match="not made by"):
            prepare_directory(thesis, plans[0], force=force)
    assert (thesis / "chapter1.tex").read_text() == "years of work"
    assert sorted(os.listdir(thesis)) == ["chapter1.tex"]


@pytest.mark.parametrize("manifest_text", ["", "{\"plan_h", "null", "[]"])
def test_a_half_written_manifest_resumes_by_the_seals(tmp_path, plans, manifest_text):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs").mkdir()
    (out / MANIFEST).write_text(manifest_text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert prepare_directory(out, plans[0], force=False) is True
    assert json.loads((out / MANIFEST).read_text())["plan_hash"]


def test_second_run_on_a_locked_directory_is_told(tmp_path, plans):
    out = tmp_path / "out"
    prepare_directory(out, plans[0], force=False)
    with DirectoryLock(out):
        o = run_cli(["reproduce", "--quick", "--out", str(out)])
        check_outcome(o, expect="refused")
        assert "in use by another pillarflow run" in o.err
    # released: usable again (and the lock does not make the directory foreign)
    lock = DirectoryLock(out).acquire()
    lock.release()


def test_many_damaged_records_one_warning(tmp_path):
    paths = []
    for i in range(5):
        p = tmp_path / f"r{i}.csv"
        p.write_text(RECORD)
        cache.seal(p)
        paths.append(p)
    for p in paths[1:]:
        p.write_text(RECORD[:100])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cache.valid_records([*paths, tmp_path / "missing.csv"]) == [True] + [False] * 5
    assert len(caught) == 1 and "4 cached record(s)" in str(caught[0].message)

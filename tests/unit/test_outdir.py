"""The --out rule (madl.io.outdir): checked before the work, claimed, cleaned of what madl wrote, marked until done."""

from __future__ import annotations

import json
import os

import pytest

from madl.io.outdir import MARKER, RECORD, OutputFolderError, claim_folder, is_incomplete


def _claim_and_write(folder, files: dict[str, str], command: str = "solve", force: bool = False):
    claim = claim_folder(folder, command, force=force)
    assert is_incomplete(folder)
    for rel, text in files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_text(text, encoding="utf-8")
    return claim


def test_a_new_folder_is_created_marked_and_completed(tmp_path):
    folder = tmp_path / "a" / "b"
    claim = _claim_and_write(folder, {"summary.json": "{}", "sub/trajectory.csv": "t\n0\n"})
    assert "madl solve started" in (folder / MARKER).read_text(encoding="utf-8")
    claim.complete()
    assert not is_incomplete(folder)
    record = json.loads((folder / RECORD).read_text(encoding="utf-8"))
    assert record["complete"] is True and record["written"] == ["sub/trajectory.csv", "summary.json"]


def test_a_madl_folder_is_reused_without_the_files_of_the_last_run(tmp_path):
    folder = tmp_path / "out"
    _claim_and_write(folder, {"summary.json": "{}", "path.png": "old", "touch-rigid/summary.json": "{}"}).complete()
    (folder / "notes.txt").write_text("mine", encoding="utf-8")
    claim = _claim_and_write(folder, {"summary.json": "{}", "path.svg": "new"})
    claim.complete()
    assert sorted(p.name for p in folder.iterdir()) == [RECORD, "notes.txt", "path.svg", "summary.json"]
    assert (folder / "notes.txt").read_text(encoding="utf-8") == "mine"


def test_an_interrupted_run_is_cleaned_up_to_what_was_there_before_it(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "mine.txt").write_text("keep", encoding="utf-8")
    _claim_and_write(folder, {"path.png": "partial", "touch-rigid/trajectory.csv": "partial"}, force=True)
    # no complete(): the run was interrupted, INCOMPLETE stays
    assert is_incomplete(folder)
    claim_folder(folder, "solve").complete()
    assert sorted(p.name for p in folder.iterdir()) == [RECORD, "mine.txt"]


def test_a_foreign_non_empty_folder_needs_force(tmp_path):
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "thesis.tex").write_text("x", encoding="utf-8")
    with pytest.raises(OutputFolderError, match=r"not empty and was not written by madl .*--force"):
        claim_folder(folder, "solve")
    assert not is_incomplete(folder) and sorted(os.listdir(folder)) == ["thesis.tex"]
    claim = _claim_and_write(folder, {"summary.json": "{}"}, force=True)
    claim.complete()
    assert json.loads((folder / RECORD).read_text(encoding="utf-8"))["kept"] == ["thesis.tex"]
    claim_folder(folder, "solve").complete()  # now a madl folder: its own file goes, the user's stays
    assert sorted(os.listdir(folder)) == [RECORD, "thesis.tex"]


def test_a_record_never_removes_anything_outside_the_folder(tmp_path):
    folder = tmp_path / "out"
    outside = tmp_path / "precious.txt"
    outside.write_text("x", encoding="utf-8")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "summary.json").write_text("x", encoding="utf-8")
    folder.mkdir()
    (folder / "link").symlink_to(tmp_path / "elsewhere")
    (folder / RECORD).write_text(json.dumps({"madl": "result folder", "complete": True,
                                             "written": ["../precious.txt", "/etc/hostname", "link/summary.json"]}),
                                 encoding="utf-8")
    claim_folder(folder, "solve")
    assert outside.exists() and (tmp_path / "elsewhere" / "summary.json").exists()


@pytest.mark.parametrize("make, target, message", [
    (lambda t: (t / "afile").write_text("", encoding="utf-8"), "afile", "is a file; give a folder"),
    (lambda t: (t / "afile").write_text("", encoding="utf-8"), "afile/sub",
     "a part of the path is a file, not a folder"),
    (lambda t: None, "/dev/null", "is not a folder (a device, pipe or socket); give a folder"),
    (lambda t: None, "x" * 300, "the path is too long for the file system"),
    (lambda t: None, "", "an empty path"),
    (lambda t: None, "/proc/madl-out", "cannot be used"),
])
def test_folders_that_cannot_be_used_are_refused_before_anything_is_written(tmp_path, monkeypatch, make, target,
                                                                            message):
    monkeypatch.chdir(tmp_path)
    make(tmp_path)
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(OutputFolderError, match="^--out ") as info:
        claim_folder(target, "solve")
    assert message in str(info.value)
    assert sorted(os.listdir(tmp_path)) == before


def test_a_read_only_folder_is_refused(tmp_path, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(folder) else real_access(p, mode))
    with pytest.raises(OutputFolderError, match="is not writable"):
        claim_folder(folder / "new", "solve")


def test_abandon_rolls_back_an_untouched_folder_and_explains_a_touched_one(tmp_path):
    folder = tmp_path / "new"
    claim_folder(folder, "payload").abandon("stopped by an error: bad")
    assert not folder.exists()
    claim = _claim_and_write(folder, {"payload_attempts.csv": "partial"}, command="payload")
    claim.abandon("stopped by an error: bad")
    assert (folder / MARKER).read_text(encoding="utf-8").startswith("payload stopped: stopped by an error: bad")


def test_abandon_keeps_a_reused_folder_madl_s(tmp_path):
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine", encoding="utf-8")
    _claim_and_write(folder, {"summary.json": "{}"}, force=True).complete()
    claim_folder(folder, "solve").abandon("stopped by an error: bad")  # nothing written this time
    assert sorted(os.listdir(folder)) == [RECORD, "notes.txt"] and not is_incomplete(folder)
    claim_folder(folder, "solve").complete()  # still madl's folder: no --force needed

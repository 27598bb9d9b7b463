"""Config files that are not what they should be: one line naming the path and the problem, never a hang.

Issue 15, items 1, 6, 7, 8 and 10: special files and encodings, YAML 1.1 forms,
duplicate keys, alias bombs, strict types, the error printer on hostile text
and huge bad input.
"""

from __future__ import annotations

import json
import os
import threading
import time

import pytest
import yaml

from madl.config.load import (MAX_PROBLEMS, config_to_dict, load_config, parse_config)
from madl.errors import ConfigError
from tests.conftest import paper_dict


def _problems(data) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    return info.value.problems


def _load_problems(path) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return info.value.problems


def _within(seconds: float, fn):
    """Run ``fn`` in a thread; fail (instead of hanging the suite) when it takes longer than ``seconds``."""
    box = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test below
            box["error"] = exc

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"still running after {seconds} s"
    if "error" in box:
        raise box["error"]
    return box.get("value")


# --- item 1: paths that are not readable text files --------------------------------------------------------

def test_a_folder_named_like_an_example_says_how_to_reach_the_example(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper-case1").mkdir()
    (line,) = _load_problems("paper-case1")
    assert line.startswith("config 'paper-case1': is a folder here, and it hides the bundled example paper-case1")
    assert "example:paper-case1" in line
    assert load_config("example:paper-case1").name == "paper-case1"


@pytest.mark.parametrize("name, make, problem", [
    ("x.toml", lambda p: p.mkdir(), "is a folder, not a text file"),
    ("fifo.toml", lambda p: os.mkfifo(p), "is a named pipe (FIFO), not a text file"),
    ("zero.toml", lambda p: p.symlink_to("/dev/zero"), "is a character device, not a text file"),
    ("latin1.toml", lambda p: p.write_bytes(b'name = "caf\xe9"\n'),
     "is not UTF-8 text (byte 0xe9 at line 1, column 12); save it as UTF-8"),
    ("utf16.toml", lambda p: p.write_bytes('name = "x"\n'.encode("utf-16")), "is UTF-16 text; save it as UTF-8"),
    ("binary.toml", lambda p: p.write_bytes(b"name = 1\x00\x01\x02"), "is binary (a NUL byte at offset 8), not text"),
    ("big.toml", lambda p: p.write_bytes(b"#" * (2 << 20)), "2 MiB; a config may be at most 1 MiB"),
])
def test_special_files_and_encodings_are_refused_without_reading_them(tmp_path, name, make, problem):
    path = tmp_path / name
    make(path)
    (line,) = _within(5.0, lambda: _load_problems(path))
    assert line == f"config {str(path)!r}: {problem}"


def test_empty_long_and_unreadable_paths(tmp_path, monkeypatch):
    assert _load_problems("") == ["config '': an empty name; give a config file or a bundled example "
                                  "(madl examples lists them)"]
    (line,) = _load_problems(tmp_path / ("a" * 300 + ".toml"))
    assert "the path is too long for the file system" in line and "(" in line and len(line) < 400
    path = tmp_path / "robot.toml"
    path.write_text("name = 'x'\n", encoding="utf-8")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "open", refuse)  # root reads anything: simulate a file without read permission
    (line,) = _load_problems(path)
    assert line == f"config {str(path)!r}: not readable (permission denied)"


# --- item 10: YAML 1.2, duplicate keys, strict types --------------------------------------------------------

def _yaml_with_tf(tmp_path, tf_text: str):
    data = paper_dict(1)
    text = yaml.safe_dump(data, sort_keys=False).replace("  tf: 1.9", f"  tf: {tf_text}")
    assert f"  tf: {tf_text}" in text
    path = tmp_path / "robot.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("text", ["1:30", "0x10", "0o17", "yes", "2024-01-01"])
def test_yaml_1_1_forms_are_strings_not_numbers(tmp_path, text):
    (line,) = _load_problems(_yaml_with_tf(tmp_path, text))
    assert line == f'task.tf = "{text}" s: must be a number (a string here: write the number without quotes)'


def test_yaml_1_2_numbers_are_read(tmp_path):
    assert load_config(_yaml_with_tf(tmp_path, "2.5e0")).task.tf == 2.5
    assert load_config(_yaml_with_tf(tmp_path, "3")).task.tf == 3.0


def test_duplicate_keys_are_refused_in_yaml_and_json(tmp_path):
    path = _yaml_with_tf(tmp_path, "1.9\n  tf: 2.0")
    (line,) = _load_problems(path)
    assert line.startswith(f"{path}: duplicate key 'tf' (line ")
    data = json.dumps(paper_dict(1))
    path = tmp_path / "robot.json"
    path.write_text(data[:-1] + ', "name": "twice"}', encoding="utf-8")
    assert _load_problems(path) == [f'{path}: duplicate key "name" in one object (a value may be given once)']


@pytest.mark.parametrize("where, value, line", [
    (("task", "tf"), "0.1", 'task.tf = "0.1" s: must be a number (a string here: write the number without quotes)'),
    (("task", "tf"), True, "task.tf = true s: must be a number (true/false here)"),
    (("arm", "links", 0, "modes"), True, "arm.links[0].modes = true: must be a whole number (true/false here)"),
    (("arm", "links", 0, "modes"), 2.0, "arm.links[0].modes = 2.0: must be a whole number (write 2, without a "
                                        "decimal point)"),
    (("base", "fixed"), 1, "base.fixed = 1: must be true or false"),
    (("payload", "mass"), "0", 'payload.mass = "0" kg: must be a number (a string here: write the number without '
                               'quotes)'),
])
def test_numbers_must_be_numbers(where, value, line):
    data = paper_dict(1)
    node = data
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    assert _problems(data) == [line]


def test_a_number_or_a_list_is_one_message():
    data = paper_dict(1)
    data["task"]["cost"]["R"] = "1"
    assert _problems(data) == ['task.cost.R = "1": must be a number or a list (a string here: write the number '
                               'without quotes)']
    data["task"]["cost"]["R"] = [1.0, "x", 1.0, 1.0]
    assert _problems(data) == ['task.cost.R[1] = "x": must be a number (a string here: write the number without '
                               'quotes)']


# --- items 6 and 7: the printer, huge input -----------------------------------------------------------------

def test_a_key_with_a_bracket_is_reported_where_it_is():
    data = paper_dict(1)
    data["arm"]["a[b"] = 1
    assert _problems(data) == ['arm."a[b": unknown key; allowed here: links, mode_basis, basis_payload']


def test_markup_in_values_is_kept_literally():
    data = paper_dict(1)
    data["arm"]["mode_basis"] = "[/x]"
    (line,) = _problems(data)
    assert line.startswith('arm.mode_basis = "[/x]": must be one of')


def test_huge_bad_input_prints_a_few_lines_and_a_count_in_linear_time():
    data = paper_dict(1)
    data["actuators"]["stall_torque"] = ["x"] * 10_000
    start = time.perf_counter()
    problems = _problems(data)
    small = time.perf_counter() - start
    assert len(problems) == MAX_PROBLEMS + 1
    assert problems[-1] == f"… and {10_000 - MAX_PROBLEMS} more problems (fix these first)"
    data["actuators"]["stall_torque"] = ["x"] * 90_000
    start = time.perf_counter()
    problems = _problems(data)
    large = time.perf_counter() - start
    assert problems[-1] == f"… and {90_000 - MAX_PROBLEMS} more problems (fix these first)"
    assert large < 30 * max(small, 0.05), (small, large)  # 9 times the errors: about 9 times the time, not 81


def test_a_ten_megabyte_value_is_echoed_cut():
    data = paper_dict(1)
    data["task"]["tf"] = "x" * 10_000_000
    (line,) = _problems(data)
    assert line.startswith('task.tf = "xxxx') and '…" (10000000 characters) s: must be a number' in line
    assert len(line) < 300


# --- item 8: alias bombs, nesting ---------------------------------------------------------------------------

def test_a_yaml_alias_bomb_is_refused_quickly(tmp_path):
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 10)]
    text = "\n".join(lines) + "\n" + yaml.safe_dump(paper_dict(1)).replace("  tf: 1.9", "  tf: *a9")
    path = tmp_path / "bomb.yaml"
    path.write_text(text, encoding="utf-8")
    assert len(text) < 5000
    (line,) = _within(10.0, lambda: _load_problems(path))
    assert line == f"{path}: more than 100000 values, counting each use of a YAML alias (a config has a few hundred)"


def test_deep_nesting_and_self_reference_are_refused(tmp_path):
    for name, text in (("deep.json", "[" * 50_000 + "]" * 50_000), ("deep.toml", "a = " + "[" * 50_000 + "]" * 50_000),
                       ("self.yaml", "a: &a [*a]\n")):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        (line,) = _within(10.0, lambda: _load_problems(path))
        assert "nested" in line and str(path) in line


def test_non_text_keys_and_top_levels_are_refused(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text("1: 2\n", encoding="utf-8")
    assert _load_problems(path) == [f"{path}: the key 1 is a number; keys must be text (quote it)"]
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    assert _load_problems(path) == [f"{path}: the top level must be a mapping of keys, got a list"]
    with pytest.raises(ConfigError, match="must be a mapping of keys, got a list"):
        parse_config([1, 2])


def test_round_trip_still_holds():
    cfg = load_config("example:three-link-arm")
    assert parse_config(config_to_dict(cfg)) == cfg

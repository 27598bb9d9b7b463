"""--vary paths and values: parsing, grid and zip, and the one-line errors (no solve involved)."""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import load_config
from madl.errors import ConfigError
from madl.sweeps.vary import Vary, expand_points, parse_path, parse_values, parse_vary, set_path


def test_values_lists_and_ranges():
    assert parse_values("100,200,400") == (100, 200, 400)
    assert parse_values("1.5:3.0:7") == pytest.approx((1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0), rel=0, abs=1e-15)
    log = parse_values("log:50:5000:8")
    assert len(log) == 8 and log[0] == pytest.approx(50, rel=1e-15) and log[-1] == pytest.approx(5000, rel=1e-15)
    # log-spaced: a constant ratio, to the 12 significant digits the values are rounded to (5e-13 relative each)
    np.testing.assert_allclose(np.diff(np.log(log)), np.log(100) / 7, rtol=1e-10, atol=0)
    assert parse_values("1.2:4.0:8")[5] == 3.2  # rounded: not linspace's 3.1999999999999997
    assert parse_values("true,false") == (True, False)


@pytest.mark.parametrize("text, match", [
    ("", "no values"), ("1:2", "a:b:n"), ("1:2:x", "whole number"), ("1:2:0", "1.."), ("log:0:10:3", "a, b > 0"),
    ("1,,2", "empty value"), ("a:2:3", "not a number"), ("1:2:1", "one point"),
])
def test_bad_values_name_the_problem(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_values(text)


def test_paths():
    assert parse_path("arm.links[*].EI") == ["arm", "links", "*", "EI"]
    assert parse_path("actuators.stall_torque[2]") == ["actuators", "stall_torque", 2]
    for bad in ("", "arm..links", "arm.links[x]", "arm.1links"):
        with pytest.raises(ConfigError, match="--vary"):
            parse_path(bad)
    with pytest.raises(ConfigError, match="PATH=VALUES"):
        parse_vary("task.tf")


def test_set_path_wildcard_and_index():
    data = {"arm": {"links": [{"EI": 1.0}, {"EI": 2.0}]}, "actuators": {"stall_torque": [1, 2, 3]}}
    assert set_path(data, "arm.links[*].EI", 5.0) == ["arm.links[0].EI", "arm.links[1].EI"]
    assert [link["EI"] for link in data["arm"]["links"]] == [5.0, 5.0]
    set_path(data, "actuators.stall_torque[2]", 9)
    assert data["actuators"]["stall_torque"] == [1, 2, 9]
    with pytest.raises(ConfigError, match=r"arm.links has 2 entries \(index 4\)"):
        set_path(data, "arm.links[4].EI", 1.0)
    with pytest.raises(ConfigError, match="arm.linkz is not in the config"):
        set_path(data, "arm.linkz[*].EI", 1.0)


def test_grid_and_zip_points_are_validated_configs():
    cfg = load_config("paper-case1")
    grid = expand_points(cfg, [parse_vary("task.tf=1.5,2"), parse_vary("arm.links[*].EI=100,200,400")])
    assert len(grid) == 6
    assert grid[1].params == {"task.tf": 1.5, "arm.links[*].EI": 200}
    assert grid[1].config.task.tf == 1.5 and [link.EI for link in grid[1].config.arm.links] == [200.0, 200.0]
    zipped = expand_points(cfg, [parse_vary("task.tf=1.5,2"), parse_vary("arm.links[0].EI=100,200")], zip=True)
    assert [p.params for p in zipped] == [{"task.tf": 1.5, "arm.links[0].EI": 100}, {"task.tf": 2, "arm.links[0].EI": 200}]
    assert [link.EI for link in zipped[1].config.arm.links] == [200.0, 800.0]
    with pytest.raises(ConfigError, match="same number of values"):
        expand_points(cfg, [Vary("task.tf", (1.5, 2.0)), Vary("arm.links[0].EI", (1.0,))], zip=True)
    with pytest.raises(ConfigError, match=r"point 1 \(arm.links\[\*\].EI=-5\): arm.links\[0\].EI = -5 N·m²: must be > 0"):
        expand_points(cfg, [parse_vary("arm.links[*].EI=5,-5")])
    with pytest.raises(ConfigError, match="base.wheel_radiuz: unknown key"):
        expand_points(cfg, [parse_vary("base.wheel_radiuz=0.1")])

"""payload_attempts.csv: a failed attempt's missing numbers are empty cells, not sentinels or NaN text."""

from __future__ import annotations

import math

import numpy as np
import pytest

from madl.errors import InputError
from madl.io.folders import write_attempts
from madl.io.timeseries import read_timeseries
from madl.ocp.result import SolveStatus
from madl.payload.result import Attempt, SeedRoute


def _attempts():
    ok = Attempt(payload_kg=1.0, status=SolveStatus.SUCCESS, route=SeedRoute.DEFAULT, max_torque_ratio=0.75,
                 binding_actuator="tau_2", binding_time_s=1.87, cost=125.06, solve_time_s=3.0)
    # as Attempt.of builds a failed one: ratio inf, no binding time, the last iterate's cost
    failed = Attempt(payload_kg=2.0, status=SolveStatus.NOT_CONVERGED, route=SeedRoute.WARM,
                     max_torque_ratio=math.inf, cost=193.27, solve_time_s=5.0, n_solves=2)
    return [ok, failed]


def test_a_failed_attempt_has_empty_cells_where_it_has_no_value(tmp_path):
    path = tmp_path / "payload_attempts.csv"
    write_attempts(path, _attempts())
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == ["payload [kg]", "max_torque_ratio", "converged", "allowed", "cost",
                                   "binding_time [s]", "solves", "solve_time [s]"]
    failed = lines[2].split(",")
    assert failed == ["2.0", "", "0.0", "0.0", "", "", "2.0", "5.0"]
    assert "nan" not in path.read_text().lower() and "e+300" not in path.read_text()

    table = read_timeseries(path, missing=True)
    assert table["max_torque_ratio"][0] == 0.75 and table["cost"][0] == 125.06 and table["binding_time"][0] == 1.87
    assert np.isnan(table["max_torque_ratio"][1]) and np.isnan(table["cost"][1]) and np.isnan(table["binding_time"][1])
    assert table["solves"].tolist() == [1.0, 2.0]


def test_a_table_of_measurements_still_refuses_an_empty_cell(tmp_path):
    path = tmp_path / "payload_attempts.csv"
    write_attempts(path, _attempts())
    with pytest.raises(InputError, match=r"line 3, column max_torque_ratio: '' is not a number"):
        read_timeseries(path)

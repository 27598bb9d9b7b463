"""The bundled sweep studies of madl run: their points (nothing solved here)."""

from __future__ import annotations

import pytest

from madl.config.schema import LinkModel
from madl.payload.result import Criterion
from madl.studies.sweeps import plan_study


def test_flexibility_is_8_log_spaced_EI_per_case():
    definition, tasks = plan_study("flexibility", [LinkModel.RIGID, LinkModel.LINEAR], [LinkModel.RIGID], modes=1)
    assert len(tasks) == 8 * 3
    ei = sorted({t.params["arm.links[*].EI"] for t in tasks})
    assert ei[0] == 50.0 and ei[-1] == 5000.0 and len(ei) == 8
    assert ei[1] / ei[0] == pytest.approx(100 ** (1 / 7), rel=1e-10)  # 12-digit rounding of log-spaced values
    assert {(t.case.link_model, t.case.criterion) for t in tasks} == {
        (LinkModel.RIGID, Criterion.TOUCH), (LinkModel.LINEAR, Criterion.TOUCH), (LinkModel.RIGID, Criterion.FEASIBLE)}
    assert all(link["modes"] == 1 and link["EI"] == t.params["arm.links[*].EI"]
               for t in tasks for link in t.config["arm"]["links"])


def test_payload_time_is_tf_from_1_2_to_4():
    _, tasks = plan_study("payload-time", [LinkModel.RIGID], [])
    assert [t.params["task.tf"] for t in tasks] == [1.2, 1.6, 2.0, 2.4, 2.8, 3.2, 3.6, 4.0]

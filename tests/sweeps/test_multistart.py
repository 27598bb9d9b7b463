"""--starts K on rigid case 1 finds both measured local maxima of the feasible NLP: 24.30 and 21.27 kg."""

from __future__ import annotations

import pytest

from madl import build_model, load_config
from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.ocp.problem import build_spec
from madl.payload.multistart import StartKind, feasible_starts
from madl.payload.result import Criterion
from madl.payload.study import find_madl


def test_start_list_is_fixed():
    starts = feasible_starts(0.5, 9)
    assert [s.kind for s in starts[:3]] == [StartKind.UNBOUNDED, StartKind.STRAIGHT, StartKind.UNBOUNDED]
    assert [s.mesh_factor for s in starts[:3]] == [1, 1, 2]
    assert starts[7].kind is StartKind.PERTURBED and starts[8].rng_seed == 2
    assert feasible_starts(0.5, 9) == starts
    with pytest.raises(InputError, match="starts = 0"):
        feasible_starts(0.5, 0)


def test_two_starts_find_both_maxima_of_rigid_case1():
    spec = build_spec(build_model(load_config("paper-case1"), LinkModel.RIGID), impose_bounds=False)
    study = find_madl(spec, Criterion.FEASIBLE, starts=2)
    ms = study.starts
    # measured (docs/case-studies.md): 24.2995 kg from the unbounded optimum on 100 intervals, 21.2679 kg from a
    # straight line; IPOPT's tol 1e-8 and the 1e-4 polishing margin put both well inside 0.01 kg
    found = sorted(m.payload_kg for m in ms.maxima)
    assert len(found) == 2
    assert found[0] == pytest.approx(21.27, abs=0.01) and found[1] == pytest.approx(24.30, abs=0.01)
    assert study.result.payload_max_kg == pytest.approx(24.30, abs=0.01) and ms.best.start.index == 0
    assert all(o.result.trajectory.success for o in ms.outcomes)  # both replay to the goal
    summary = study.summary()
    assert [m["starts"] for m in summary["multi_start"]["maxima"]] == [[0], [1]]
    assert "2 distinct maxima" in summary["message"]


@pytest.mark.slow
def test_payload_starts_on_a_local_cluster(tmp_path):
    import json

    from typer.testing import CliRunner

    from madl.cli.app import app

    res = CliRunner().invoke(app, ["payload", "paper-case1", "--link-model", "rigid", "--criterion", "feasible",
                                   "--starts", "3", "--workers", "2", "--json", "--out", str(tmp_path / "p")])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    found = sorted(m["payload_kg"] for m in data["multi_start"]["maxima"])
    assert found == [pytest.approx(21.27, abs=0.01), pytest.approx(24.30, abs=0.01)]
    assert (tmp_path / "p" / "summary.json").is_file()

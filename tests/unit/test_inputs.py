"""Bad numeric inputs (tables, motions, payloads) fail with one clear InputError/ConfigError."""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.errors import ConfigError, InputError
from madl.model.model import build_model
from madl.ocp.problem import MaxPayload
from madl.sim.motion import task_reference_motion
from madl.sim.prescribed import PrescribedMotion, simulate_prescribed
from madl.sim.simulate import TorqueTable, simulate
from tests.conftest import paper_dict

U = ["tau_r", "tau_l", "tau_1", "tau_2"]


@pytest.fixture(scope="module")
def rigid():
    return build_model(parse_config(paper_dict(0)), LinkModel.RIGID)


@pytest.mark.parametrize("text, message", [
    ("t,tau_r,tau_l,tau_1,tau_2\n0,0,0,0\n1,0,0,0,0\n", "line 2: 4 values, the header has 5 columns"),
    ("t,tau_r,tau_l,tau_1,tau_2\n\n", "need a header line and at least one row"),
    ("t,tau_r,tau_r,tau_1,tau_2\n0,0,0,0,0\n1,0,0,0,0\n", "duplicated column tau_r"),
    ("t,tau_r,tau_l,tau_1,tau_2\n0,0,0,x,0\n1,0,0,0,0\n", "column tau_1: 'x' is not a number"),
    ("t,tau_r,tau_l,tau_1,tau_2\n0,0,0,0,0\ninf,0,0,0,0\n", "column t: 'inf' is not finite"),
    ("t,tau_r,tau_l,tau_1,tau_2\n1,0,0,0,0\n0,0,0,0,0\n", "strictly increasing"),
])
def test_torque_table_errors(tmp_path, text, message):
    path = tmp_path / "u.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=message):
        TorqueTable.from_csv(path, U)


def test_torque_table_accepts_a_byte_order_mark_and_units(tmp_path):
    path = tmp_path / "u.csv"
    path.write_text("\ufefft [s],tau_r [N*m],tau_l,tau_1,tau_2\n0,1,2,3,4\n1,1,2,3,4\n", encoding="utf-8")
    table = TorqueTable.from_csv(path, U)
    np.testing.assert_allclose(table(0.5), [1, 2, 3, 4], rtol=0, atol=0)


def test_motion_and_payload_errors(rigid):
    t = np.linspace(0, 1, 11)
    with pytest.raises(InputError, match="column t contains NaN"):
        PrescribedMotion(t=np.r_[0.0, np.nan, t[2:]], joints=np.zeros((2, 11)))
    with pytest.raises(InputError, match="needs wheel angles"):
        simulate_prescribed(rigid, PrescribedMotion(t=t, joints=np.zeros((2, 11))))
    with pytest.raises(InputError, match="joints has 3 rows"):
        simulate_prescribed(rigid, PrescribedMotion(t=t, joints=np.zeros((3, 11)), wheels=np.zeros((2, 11))))
    x0 = np.zeros(rigid.layout.nx)
    with pytest.raises(InputError, match="payload"):
        simulate(rigid, x0, None, 1.0, payload=np.array([-1.0, 0.0]))
    with pytest.raises(InputError, match="t_eval"):
        simulate(rigid, x0, None, 1.0, t_eval=np.array([0.0, 2.0]))
    with pytest.raises(InputError, match="x0 has shape"):
        simulate(rigid, x0[:-1], None, 1.0)
    # one payload check, one message, wherever a payload enters
    for call in (lambda: rigid.payload_vector(-2.0), lambda: rigid.parameters([-2.0, 0.0]),
                 lambda: simulate(rigid, x0, None, 1.0, payload=np.array([-2.0, 0.0]))):
        with pytest.raises(InputError, match=r"payload\.mass = -2\.0 kg: must be a finite number >= 0"):
            call()
    with pytest.raises(InputError, match=r"payload\.inertia = nan kg·m²: must be a finite number >= 0"):
        rigid.payload_vector(1.0, float("nan"))


def test_max_payload_objective_errors():
    with pytest.raises(InputError, match=r"MaxPayload\.effort_weight = 0: must be > 0"):
        MaxPayload(effort_weight=0.0)
    with pytest.raises(InputError, match=r"MaxPayload\.effort_weight = -1e-05: must be a finite number >= 0"):
        MaxPayload(effort_weight=-1e-5)
    with pytest.raises(InputError, match=r"MaxPayload\.m_max = 1\.0 kg: must be > m_min = 2\.0 kg"):
        MaxPayload(m_min=2.0, m_max=1.0)


def _with_goal(x, y, phi_deg):
    data = paper_dict(0)
    data["task"]["start"]["base"] = {"x": 0.0, "y": 0.0, "phi_deg": 0.0}
    data["task"]["goal"]["base"] = {"x": x, "y": y, "phi_deg": phi_deg}
    return build_model(parse_config(data), LinkModel.RIGID)


def test_reference_motion_refuses_reversing_and_accepts_equivalent_headings():
    with pytest.raises(ConfigError, match="reverse or turn on the spot"):
        task_reference_motion(_with_goal(-1.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="reverse or turn on the spot"):
        task_reference_motion(_with_goal(1.0, 0.0, 180.0))
    a = task_reference_motion(_with_goal(1.0, 0.3, -10.0))
    b = task_reference_motion(_with_goal(1.0, 0.3, 350.0))
    np.testing.assert_allclose(a.base_path, b.base_path, rtol=0, atol=1e-12)

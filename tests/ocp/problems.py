"""Small optimal-control problems with known answers, shared by the ocp tests."""

from __future__ import annotations

import copy
from functools import lru_cache

from madl import build_model
from madl.config.load import parse_config
from madl.ocp.problem import build_spec
from tests.conftest import paper_dict, single_link_dict


def link_dict(*, link_model="rigid", modes=0, EI=800.0, theta=1.0, tf=1.0, payload=0.0,
              stall=20.0, slope=1.0, cost=None) -> dict:
    """One link (L = 1 m, 3 kg) on a fixed pedestal, rest to rest from 0 to ``theta``."""
    d = single_link_dict(modes, link_model=link_model, mass=3.0, length=1.0, EI=EI, payload=payload)
    d["task"] = {"tf": tf, "start": {"joints": [0.0]}, "goal": {"joints": [theta]}}
    if cost:
        d["task"]["cost"] = cost
    d["actuators"] = {"stall_torque": [stall], "slope": [slope]}
    return d


@lru_cache(maxsize=None)
def _model(key: str):
    import json

    return build_model(parse_config(json.loads(key)))


def model_of(d: dict):
    import json

    return _model(json.dumps(d, sort_keys=True))


def link_spec(*, bounds: bool = False, **kw):
    return build_spec(model_of(link_dict(**kw)), impose_bounds=bounds)


def paper_spec(link_model: str = "rigid", modes: int = 1, payload: float | None = None, bounds: bool = False):
    d = copy.deepcopy(paper_dict(modes))
    d["link_model"] = link_model
    return build_spec(model_of(d), payload_mass=payload, impose_bounds=bounds)


def two_link_free_goal_dict() -> dict:
    """A fixed-base two-link rigid arm; the goal fixes only the end effector."""
    return {
        "name": "two-link-free-goal",
        "link_model": "rigid",
        "base": {"fixed": True},
        "arm": {"links": [{"length": 1.0, "mass": 3.0, "EI": 800.0, "modes": 0},
                          {"length": 1.0, "mass": 3.0, "EI": 800.0, "modes": 0}]},
        "payload": {"mass": 0.5},
        "actuators": {"stall_torque": [50.0, 50.0], "slope": [2.5, 2.5]},
        "task": {
            "tf": 1.0,
            "start": {"joints": [0.3, 1.2]},
            "goal": {"end_effector": [0.2, 1.4], "elbow": "positive", "free": True},
        },
    }


def count_band_lus(monkeypatch, module) -> list[int]:
    """Replace ``module.BandLU`` with a subclass that records, at each construction, how many band LUs are alive
    (through a weak set: CPython frees an unreferenced one at once). Returns that record."""
    import weakref

    from madl.ocp.indirect.newton_matrix import BandLU

    live: weakref.WeakSet = weakref.WeakSet()
    alive_when_built: list[int] = []

    class Counted(BandLU):
        def __init__(self, *args, **kwargs):
            alive_when_built.append(len(live))
            super().__init__(*args, **kwargs)
            live.add(self)

    monkeypatch.setattr(module, "BandLU", Counted)
    return alive_when_built

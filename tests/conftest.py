"""Shared fixtures: small configurations built from dicts, so tests stay fast."""

from __future__ import annotations

import copy

import pytest

from madl.config.load import config_to_dict, load_config, parse_config


@pytest.fixture(autouse=True)
def _no_background_compiles(monkeypatch):
    """Tests compile at -O1 only (the default's first compile, the same cache entries), so that no -O2 compile of
    madl.codegen outlives the run or shares its cores; tests/unit/test_codegen.py unsets it to test that."""
    monkeypatch.setenv("MADL_CFLAGS", "-O1")


def paper_dict(modes: int = 1) -> dict:
    """The bundled paper-case1 config as a dict, with ``modes`` assumed modes per link."""
    data = copy.deepcopy(config_to_dict(load_config("paper-case1")))
    for link in data["arm"]["links"]:
        link["modes"] = modes
    return data


def single_link_dict(modes: int, *, basis: str = "clamped_free", length: float = 1.0, mass: float = 3.0,
                     EI: float = 800.0, payload: float = 0.0, payload_inertia: float = 0.0,
                     hub_inertia: float = 0.0, gravity: float = 0.0, link_model: str = "linear") -> dict:
    """One link on a fixed pedestal."""
    return {
        "name": "single-link",
        "link_model": link_model,
        "gravity": gravity,
        "base": {"fixed": True},
        "arm": {"mode_basis": basis, "links": [
            {"length": length, "mass": mass, "EI": EI, "modes": modes, "hub_inertia": hub_inertia}]},
        "payload": {"mass": payload, "inertia": payload_inertia},
    }


@pytest.fixture(scope="session")
def paper_config_1mode():
    return parse_config(paper_dict(1))

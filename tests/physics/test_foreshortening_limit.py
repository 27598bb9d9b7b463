"""The nonlinear links with their foreshortening removed are the linear links.

The nonlinear model's shape functions are g = [1, x, φ_k, S_jk] (madl.model.parameters), the S_jk
carrying the foreshortening u = −Σ S_jk δ_j δ_k. Scaling the S_jk rows of the parameter vector
(G, m1, g_tip, samples) by λ gives, at λ = 0, a nonlinear model without foreshortening, which must be
the linear model, derived and compiled on its own: same f at every state. This is also the homotopy
that took the nonlinear three-mode optimum of case 1 to the linear one (docs/case-studies.md, *Damping*).
"""

from __future__ import annotations

import numpy as np
import pytest

from madl.config.load import parse_config
from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.model.model import build_model
from madl.model.parameters import n_shape_functions
from tests.conftest import paper_dict


def without_foreshortening(model, p: np.ndarray, lam: float) -> np.ndarray:
    """p of the nonlinear ``model`` with each link's S_jk shape functions scaled by ``lam``."""
    layout, p = model.parameter_layout, p.copy()
    for i, n in enumerate(layout.n_modes):
        d = np.ones(n_shape_functions(n, True))
        d[2 + n:] = lam
        k = layout.link_slice(i).start
        for name, (r, c) in layout.shapes(i).items():
            block = p[k:k + r * c].reshape((r, c), order="F")
            if name == "G":
                block = d[:, None] * block * d[None, :]
            elif name in ("m1", "g_tip", "samples"):
                block = d[:, None] * block
            p[k:k + r * c] = block.ravel(order="F")
            k += r * c
    return p


@pytest.mark.parametrize("modes", [1, 2])
def test_nonlinear_links_without_foreshortening_are_the_linear_links(modes):
    data = paper_dict(modes)
    for link in data["arm"]["links"]:
        link["kelvin_voigt"] = 1.2e-4
    cfg = parse_config(data)
    nonlinear, linear = build_model(cfg, LinkModel.NONLINEAR), build_model(cfg, LinkModel.LINEAR)
    lay = nonlinear.layout
    rng = np.random.default_rng(5)
    for payload in (0.5, 4.0):
        p_nl = nonlinear.parameters(np.array([payload, 0.0]))
        p_lin = linear.parameters(np.array([payload, 0.0]))
        p0 = without_foreshortening(nonlinear, p_nl, 0.0)
        assert p0.size == p_nl.size > p_lin.size  # the kernels are still there, only zeroed
        for _ in range(4):
            x = np.r_[rng.uniform(-1, 1, lay.nq), rng.standard_normal(lay.nv)]
            x[lay.q_flex] *= 0.05
            u = rng.uniform(-20, 20, lay.nu)
            f_lin = np.asarray(linear.functions.f(x, u, p_lin)).ravel()
            f0 = np.asarray(nonlinear.functions.f(x, u, p0)).ravel()
            f1 = np.asarray(nonlinear.functions.f(x, u, p_nl)).ravel()
            scale = np.max(np.abs(f_lin))
            assert np.max(np.abs(f0 - f_lin)) < 1e-10 * scale
            # and the foreshortening does matter at these states, so the comparison can fail
            assert np.max(np.abs(f1 - f_lin)) > 1e-6 * scale


def test_the_model_s_foreshortening_scale_is_the_scaled_kernels():
    """Model.with_foreshortening puts λ into p as the independent scaling above does, and f follows it."""
    data = paper_dict(2)
    cfg = parse_config(data)
    nonlinear, linear = build_model(cfg, LinkModel.NONLINEAR), build_model(cfg, LinkModel.LINEAR)
    payload = np.array([3.0, 0.0])
    p_nl = nonlinear.parameters(payload)
    for lam in (0.0, 0.3, 1.0):
        scaled = nonlinear.with_foreshortening(lam)
        assert scaled.derivation_key == nonlinear.derivation_key  # same functions, no rebuild
        # the same numbers computed two ways (a scaling of the same floats): equal to rounding
        np.testing.assert_allclose(scaled.parameters(payload), without_foreshortening(nonlinear, p_nl, lam),
                                   rtol=1e-14, atol=1e-15)
    # and the cache keeps the scales apart: the unscaled model's p is unchanged after the scaled ones
    np.testing.assert_array_equal(nonlinear.parameters(payload), p_nl)
    assert not np.allclose(nonlinear.with_foreshortening(0.0).parameters(payload), p_nl)
    with pytest.raises(InputError, match="foreshortening = 1.5: must be a number in \\[0, 1\\]"):
        nonlinear.with_foreshortening(1.5)
    with pytest.raises(InputError, match="only the nonlinear links have foreshortening; this model's links are linear"):
        linear.with_foreshortening(0.5)

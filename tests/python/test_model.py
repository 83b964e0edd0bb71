"""ttmr.Model: the plant's state derivative and the terms of eq (19), as NumPy."""

from __future__ import annotations

import numpy as np
import pytest

import ttmr

TERMS = {
    "mass_matrix",
    "bias",
    "input_matrix",
    "swivel_disturbance",
    "swivel_mass_matrix",
    "swivel_bias",
    "friction",
    "acceleration",
    "psi_dot",
    "xi_dot",
}


@pytest.fixture(params=ttmr.PRESETS)
def preset_model(request) -> ttmr.Model:
    return ttmr.Model(ttmr.Scenario.preset(request.param))


def test_mass_matrix_is_symmetric_positive_definite(preset_model):
    moving = preset_model.initial_state.copy()
    names = preset_model.state_names
    moving[names.index("v_q")] = 0.5
    moving[names.index("omega_q")] = 0.1
    for state in (preset_model.initial_state, moving):
        m = preset_model.terms(state)["mass_matrix"]
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())
        assert np.all(np.linalg.eigvalsh(m) > 0)


def test_terms_have_the_documented_shapes(preset_model):
    terms = preset_model.terms(preset_model.initial_state, [1.0, -1.0])
    assert set(terms) == TERMS
    names = preset_model.state_names
    speeds = 2 + names.count("omega_n")
    casters = sum(name.startswith("psi_") for name in names)
    assert terms["mass_matrix"].shape == (speeds, speeds)
    assert terms["swivel_mass_matrix"].shape == (speeds, speeds)
    assert terms["input_matrix"].shape == (speeds, 2)
    for name in ("bias", "swivel_disturbance", "swivel_bias", "friction", "acceleration"):
        assert terms[name].shape == (speeds,), name
    assert terms["psi_dot"].shape == (casters,)
    assert terms["xi_dot"].shape == (4,)
    for value in terms.values():
        assert value.dtype == np.float64


def test_state_derivative_of_the_initial_state_is_finite(preset_model):
    state = preset_model.initial_state
    derivative = preset_model.state_derivative(state, [1.0, 1.0])
    assert derivative.shape == state.shape
    assert derivative.dtype == np.float64
    assert np.all(np.isfinite(derivative))


def test_derivative_agrees_with_the_terms(preset_model):
    state = preset_model.initial_state
    names = preset_model.state_names
    tau = [0.7, -0.3]
    derivative = preset_model.state_derivative(state, tau)
    terms = preset_model.terms(state, tau)
    speeds = slice(names.index("v_q"), None)
    np.testing.assert_allclose(derivative[speeds], terms["acceleration"], rtol=1e-12, atol=1e-15)


def test_equal_torques_accelerate_straight_ahead(paper_circle):
    model = ttmr.Model(paper_circle)
    terms = model.terms(model.initial_state, [1.0, 1.0])
    v_dot, omega_dot = terms["acceleration"][:2]
    assert v_dot > 0
    assert omega_dot == pytest.approx(0.0, abs=1e-12)


def test_layout_and_initial_state(paper_circle):
    model = ttmr.Model(paper_circle)
    assert model.state_names == [
        "x_n", "y_n", "theta_n", "theta_q", "psi_1", "psi_2", "psi_3", "psi_4", "v_q", "omega_q"
    ]
    assert model.dynamics == "paper"
    assert model.swivel_disturbance is True
    assert model.trailer_count == 1
    # The run starts from the model's initial state.
    result = ttmr.run(paper_circle)
    first = np.array([result[name][0] for name in model.state_names])
    np.testing.assert_array_equal(first, model.initial_state)


def test_free_trailer_has_omega_n():
    model = ttmr.Model(ttmr.Scenario.preset("paper-four-casters-free"))
    assert model.state_names[-1] == "omega_n"
    assert model.terms(model.initial_state)["mass_matrix"].shape == (3, 3)


def test_inputs_accept_lists_tuples_and_arrays(paper_circle):
    model = ttmr.Model(paper_circle)
    state = model.initial_state
    expected = model.state_derivative(state, [1.0, 2.0])
    for s, tau in ((list(state), (1.0, 2.0)), (tuple(state), np.array([1.0, 2.0]))):
        np.testing.assert_array_equal(model.state_derivative(s, tau), expected)
    np.testing.assert_array_equal(
        model.state_derivative(state.astype(np.float32).astype(np.float64), [1, 2]), expected
    )


def test_outlines_place_the_vehicle(paper_circle):
    model = ttmr.Model(paper_circle)
    shapes = model.outlines(model.initial_state)
    assert shapes["robot"].shape == (4, 2)
    assert [t.shape for t in shapes["trailers"]] == [(4, 2)]
    assert [d.shape for d in shapes["drawbars"]] == [(3, 2)]
    assert [c.shape for c in shapes["casters"]] == [(2, 2)] * 4
    # At rest on the reference: q at the origin, the drawbar runs from q to n.
    np.testing.assert_allclose(shapes["drawbars"][0][0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(shapes["drawbars"][0][2], model.initial_state[:2], atol=1e-12)
    # The robot's outline is centred on its centre of mass, ahead of q.
    assert shapes["robot"][:, 0].mean() > 0.0

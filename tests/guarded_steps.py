"""Shared by the projection solver's global-step tests: step a state and check the guard's energy."""
import numpy as np

from origami_anim.metrics.gaps import gap_energy
from origami_anim.solvers.projection import ProjectionState, projection_step


def energies_never_rising(pattern, start, global_step: str, steps: int, acceleration: dict) -> np.ndarray:
    """(steps + 1, N) gap energies of `steps` projection steps from `start`, asserting after each that
    the state's own energy (what the guard compares) is the corners' and that no frame's rose."""
    state = ProjectionState(pattern, start, global_step)
    e = [gap_energy(pattern, state.corners())]
    for _ in range(steps):
        projection_step(state, **acceleration)
        e.append(gap_energy(pattern, state.corners()))
        assert np.allclose(state.energy, e[-1], rtol=1e-9, atol=1e-30)  # what the guard compares
    e = np.array(e)
    assert (np.diff(e, axis=0) <= 1e-12 * e[:-1] + 1e-15).all()
    return e

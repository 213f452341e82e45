"""Shared by the projection solver's global-step tests: step a state, check the guard's energy, see
how far a closed fold drifts."""
import numpy as np

from origami_anim.metrics.gaps import gap_energy
from origami_anim.model import generators as gen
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


def closed_pleat_drift(global_step: str, cells: int, acceleration: dict, steps: int = 10) -> float:
    """The largest corner move of an exactly closed pleated grid (cells x cells) over `steps` steps."""
    grid = gen.square_grid(cells, cells)
    exact = gen.folded_poses(grid, gen.grid_pleat_angles(grid, np.full(2, 1.5)))
    state = ProjectionState(grid, exact, global_step)
    for _ in range(steps):
        projection_step(state, **acceleration)
    return float(np.abs(state.corners() - exact.corners(grid)).max())

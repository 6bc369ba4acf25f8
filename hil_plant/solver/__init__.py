"""Fixed-step integration of the plant models: the real-time frame step and batch ``simulate()``."""

from hil_plant.solver.simulate import SimulationResult, Solver, simulate, steady_state

__all__ = ["SimulationResult", "Solver", "simulate", "steady_state"]

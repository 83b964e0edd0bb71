"""MPPI: sampling-based MPC over the exact model (docs/mppi.md).

A scenario with ``[control] type = "mppi"`` runs closed loop through :func:`ttmr.run` like any
other. :class:`Planner` is the same planner for a loop written in Python: one cycle from a state
returns the command to hold for one planning step::

    import ttmr
    from ttmr.mppi import Planner

    scenario = ttmr.Scenario.from_file("scenarios/mppi-reverse-parking.toml")
    planner, plant = Planner(scenario), ttmr.Stepper(scenario)
    ticks = round(planner.step / plant.dt)
    for k in range(100):                          # 5 s of the dock manoeuvre
        command = planner.plan(k * planner.step, plant.state)
        for _ in range(ticks):
            plant.step(velocity=command)
"""

from ttmr._core import Planner

__all__ = ["Planner"]

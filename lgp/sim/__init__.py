"""MuJoCo dynamic check of plans: the cell model from the URDF, contact settings, joint control.

Modules: :mod:`lgp.sim.urdf` (URDF records), :mod:`lgp.sim.panda_mjcf` (the cell's ``MjSpec``),
:mod:`lgp.sim.contact` (solver options, per-pair friction, patch contacts),
:mod:`lgp.sim.control` (joint tracking with gravity feed-forward and saturation reports).
"""

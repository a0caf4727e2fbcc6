"""Simulated TurtleBot-4-like robot (MuJoCo), its arena and the scripted teleoperator.

- `world`: randomised rooms (`SimConfig`, `Arena`, `make_arena`) and their MJCF; no mujoco.
- `robot`: `TurtleBotSim`, the physics, camera and evaluation queries (imports mujoco).
- `operator`: the privileged scripted expert that drives to the target.
- `record`: `record_dataset`, teleop episodes into `litevla.data.recorder`.
- `bench`: prints recording, physics and render speed.

Nothing here is imported by `import litevla`; mujoco loads only with `litevla.sim.robot`.
"""

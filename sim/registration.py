"""The env's Gymnasium ids (``import binpick`` registers them; nothing heavy is imported here)."""

ENV_IDS = {"binpick/BinPick-v0": {}, "binpick/BinPickJaw-v0": {"gripper": "parallel_jaw"}}


def register():
    """Register :data:`ENV_IDS` with Gymnasium (idempotent): ``binpick/BinPick-v0`` (suction)
    and ``binpick/BinPickJaw-v0`` (parallel jaw), both ``images`` at ``preview`` quality unless
    ``gymnasium.make`` is told otherwise."""
    import gymnasium as gym

    for name, kwargs in ENV_IDS.items():
        if name not in gym.registry:
            gym.register(name, entry_point="sim.env:BinPickEnv", kwargs=dict(kwargs))

"""Any navkit scenario as a Gymnasium environment (``navkit[gym]``): :class:`NavigationEnv`.

    import gymnasium
    import navkit.envs  # registers "navkit/Navigation-v0"

    env = gymnasium.make("navkit/Navigation-v0", scenario="case_ii")
    observation, info = env.reset(seed=1000)           # the obstacle motion of navkit run --seed 1000
    observation, reward, terminated, truncated, info = env.step(info["planner_command"])

The episode is navkit's own (:class:`navkit.sim.episode.Episode`): the same motion,
sensors, contact tests and metrics as ``navkit run``. docs/gym.md documents the spaces,
the reward and the seeding.
"""

from __future__ import annotations

from navkit.envs.navigation import (
    ENV_ID,
    NavigationEnv,
    RewardInputs,
    crowdnav_reward,
    observation_layout,
)

__all__ = ["ENV_ID", "NavigationEnv", "RewardInputs", "crowdnav_reward", "observation_layout", "register"]


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (done on import; again is harmless)."""
    import gymnasium  # noqa: PLC0415 (optional: navkit[gym])

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="navkit.envs.navigation:NavigationEnv")


register()

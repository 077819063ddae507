"""The moving obstacles' future over a background rollout (`scenes.obstacles.Forecast`), as the learned-backup
shield needs it (thesis section 4.6, Tables 4.8 and 4.9): the environment steps a clone of its obstacles (and of
the human agent that moves the human) ahead, so the real ones do not move.

- deterministic: the clone keeps the obstacles' own random streams, so it takes their true future (space has no
  randomness; a ball's next throws and the human's next targets are the ones that will come);
- stochastic: the clone gets other random streams first (`reseed`), so it takes one sampled future (the ball under
  way flies on, the throws after it and the human's later targets differ).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.obstacles import Forecast

wp.set_module_options({"enable_backward": False})

RESEED_OFFSET = 52361  # a stochastic forecast's random streams: the obstacles' own, offset per decision


@wp.kernel
def _put_vec3_kernel(src: wp.array3d(dtype=wp.vec3), offset: int, dst: wp.array3d(dtype=wp.vec3)):
    w, s, m = wp.tid()
    dst[w, offset + s, m] = src[w, s, m]


@wp.kernel
def _put_float_kernel(src: wp.array3d(dtype=wp.float32), offset: int, dst: wp.array3d(dtype=wp.float32)):
    w, s, m = wp.tid()
    dst[w, offset + s, m] = src[w, s, m]


def _put(src: wp.array, offset: int, dst: wp.array):
    kernel = _put_vec3_kernel if src.dtype == wp.vec3 else _put_float_kernel
    wp.launch(kernel, dim=src.shape, inputs=[src, offset], outputs=[dst], device=src.device)


def make_forecast(env, steps: int, samples: int, deterministic: bool, decision: int = 0) -> Forecast:
    """The forecast of `env`'s moving obstacles for `steps` decision steps from now, `samples` checks per step
    (t = dt k / samples, k = 1..samples, of each step). `decision` numbers the stochastic forecasts' streams."""
    scene, dt = env.scene, env.dt
    moving = scene.moving
    if moving is None:
        raise ValueError(f"{scene.name} has no moving obstacles to forecast")
    W = env.num_worlds
    times = dt * (np.arange(1, samples + 1) / samples)  # the checks of one step, from its start
    observations = wp.empty((steps, W, moving.observation_size), dtype=wp.float32, device=env.device)
    capsules = human_q = None
    if moving.autonomous:  # space, ball: rigid capsules that move by themselves
        twin = moving.clone()
        if not deterministic:
            twin.reseed(RESEED_OFFSET * (1 + decision))
        shape = (W, steps * samples, moving.num_rigid)
        capsules = (wp.empty(shape, dtype=wp.vec3, device=env.device),
                    wp.empty(shape, dtype=wp.vec3, device=env.device),
                    wp.empty(shape, dtype=wp.float32, device=env.device))
        for i in range(steps):
            wp.copy(observations[i], twin.observation())
            for part, dst in zip(twin.rigid_capsules_at(times), capsules):
                _put(part, i * samples, dst)
            twin.step(dt)
    else:  # the human: a clone of the body moved by a clone of the agent that moves it
        agent = env.human.clone(moving.clone())
        if not deterministic:
            agent.reseed(RESEED_OFFSET * (1 + decision))
        human_q = wp.empty((W, steps * samples, moving.num_joints), dtype=wp.float32, device=env.device)
        for i in range(steps):
            wp.copy(observations[i], agent.body.observation())
            _put(agent.step(dt, samples=samples), i * samples, human_q)
    return Forecast(steps=steps, samples=samples, capsules=capsules, human_q=human_q, observations=observations,
                    deterministic=deterministic)

"""The tasks' rewards as named terms (each summed per episode and logged as a metric, as mujoco_playground does).

- reach (section 4.5.3): `progress`, eq. 4.10: per active target (d_t - d_{t+1}) / d_init, with d the distance
  of the target to the closest tip allowed to reach it; a target counts as reached within REACH_RADIUS.
- velocity (section 3.5.1): `speed`, eq. 3.15: the mean |v| / v_max of the joints after the step.
- backup (section 4.6.1, eq. 4.11): evasive motion for a learned backup policy; terms `action` (0.4 (1 - the mean
  squared action: the quieter, the better)), `self`, `static`, `moving` (each (min(1, d / d_one))^2 with d the
  distance of that category at the step's end and d_one 0.05 / 0.1 / 0.6 m, weights 1 / 1 / 3) and `bonus` (+15
  at the end of an episode without a collision, -15 on a collision, which ends it); the reference weights.
- reach shaping (EnvConfig.reach_bonus, action_penalty, braking_penalty; off unless asked for): `reach_bonus` per
  target reached, `action_penalty` (the weight times ((max_j |a_j| - 0.95) / 0.05)^2, clipped to [0, 1], on the
  policy's action: it keeps the actions off the bounds of [-1, 1], where clipping makes them all alike) and
  `braking_penalty` (the weight times ((0.05 m - d) / 0.05 m)^2, clipped to [0, 1], with d the closest distance of
  the shield's rollout of the candidate: it keeps the robot from skimming past obstacles until the shield must
  brake). Eq. 4.10 alone rewards a target the same however late it is reached, up to the discount; the thesis'
  agents were trained with these terms too (results/diagnostics/reach_shaping.md).
- basketball (section 5.5, Table 5.2; benchmark.envs.basketball): `basket` (+1 per basket) and `aim` (per ball that
  ends, a shaping term for its closest approach to the hoop's centre); a collision ends the episode.
- the penalty baselines of Table 3.1 (baselines.penalties): "soft" adds `limit_penalty` (reduced beyond 50 % of
  a position or velocity limit) and, for reach, `collision_penalty`; "hard" counts a `violation` (any limit
  exceeded, or, for reach, a collision), which sets the reward to 0 (velocity) or -1 (reach).
"""

from __future__ import annotations

import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

REACH_RADIUS = 0.065  # m: a target counts as reached within 6.5 cm of its tip (the reference configuration)
COLLISION_PENALTY = 1.0  # soft penalty per collision (reach task)
SOFT_LIMIT = 0.5  # the soft penalty starts at this share of a position or velocity limit
PENALTY_CODES = {None: 0, "soft": 1, "hard": 2}
# eq. 4.11 with the reference weights (section 4.6.1): action; self, static, moving (d_one in m, weight); bonus
BACKUP_ACTION_WEIGHT = wp.constant(0.4)
BACKUP_D_ONE = wp.constant(wp.vec3(0.05, 0.1, 0.6))
BACKUP_WEIGHTS = wp.constant(wp.vec3(1.0, 1.0, 3.0))
BACKUP_BONUS = wp.constant(15.0)
ACTION_PENALTY_FROM = wp.constant(0.95)  # |a| from which the action penalty grows (to its weight at |a| = 1)
BRAKING_PENALTY_WITHIN = wp.constant(0.05)  # m: a closer rollout is penalised (by its full weight at 0 m)
# task-specific action components a_Ta (section 5.4) after the J joint actions: the task takes them, the shield never
# sees them ("The task-specific action component a_Ta is not influenced by the estimated risk")
TASK_ACTIONS = {"basketball": 1}


def task_actions(task: str) -> int:
    """How many task-specific action components (a_Ta) a task adds to the J joint actions (0 for most)."""
    return TASK_ACTIONS.get(task, 0)


def shaping_terms(config) -> tuple[str, ...]:
    """The reach shaping terms an EnvConfig turns on (a nonzero weight), in their column order (after the task's
    own terms): each is named as its EnvConfig field."""
    from benchmark.envs.config import REACH_SHAPING

    return tuple(name for name in REACH_SHAPING if getattr(config, name))


def term_names(task: str, penalty: str | None, shaping: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The reward terms of a task with a penalty baseline (None, "soft" or "hard") and the reach shaping terms
    (`shaping_terms`), in their column order."""
    if shaping and task != "reach":
        raise ValueError(f"the reach shaping terms {shaping} belong to the reach task, got task {task!r}")
    if task == "backup":
        if penalty is not None:
            raise ValueError("the backup task has no penalty baselines (its reward already rates collisions)")
        return ("action", "self", "static", "moving", "bonus")
    if task == "basketball":
        if penalty is not None:
            raise ValueError("the basketball task has no penalty baselines")
        return ("basket", "aim")
    main = "progress" if task == "reach" else "speed"
    if penalty == "soft":
        return (main, "limit_penalty") + (("collision_penalty",) if task == "reach" else ()) + shaping
    if penalty == "hard":
        return (main, "violation") + shaping
    return (main,) + shaping


@wp.kernel
def reach_progress_kernel(tips: wp.array2d(dtype=wp.vec3), targets: wp.array2d(dtype=wp.vec3),
                          target_arm: wp.array2d(dtype=wp.int32), d_prev: wp.array2d(dtype=wp.float32),
                          d_init: wp.array2d(dtype=wp.float32), radius: float,
                          reward: wp.array(dtype=wp.float32), reached: wp.array2d(dtype=wp.int32),
                          reached_by: wp.array2d(dtype=wp.int32), nearest: wp.array2d(dtype=wp.vec3),
                          term_sums: wp.array2d(dtype=wp.float32)):
    """Eq. 4.10 per active target (term 0, `progress`); which tip reached it."""
    w = wp.tid()
    total = float(0.0)
    for k in range(targets.shape[1]):
        best = float(1.0e9)
        arm = int(-1)
        for t in range(tips.shape[1]):
            if target_arm[w, k] < 0 or target_arm[w, k] == t:
                d = wp.length(tips[w, t] - targets[w, k])
                if d < best:
                    best = d
                    arm = t
        nearest[w, k] = tips[w, arm]
        total += (d_prev[w, k] - best) / wp.max(d_init[w, k], 1.0e-6)
        d_prev[w, k] = best
        hit = int(0)
        if best < radius:
            hit = 1
        reached[w, k] = hit
        reached_by[w, k] = arm
    reward[w] = total
    term_sums[w, 0] = term_sums[w, 0] + total


@wp.kernel
def velocity_reward_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                           p_mid: wp.array(dtype=wp.float32), p_scale: wp.array(dtype=wp.float32),
                           v_scale: wp.array(dtype=wp.float32), penalty: int, reward: wp.array(dtype=wp.float32),
                           term_sums: wp.array2d(dtype=wp.float32)):
    """Eq. 3.15 (term 0, `speed`), optionally with the soft or hard penalty of Table 3.1 (term 1)."""
    w = wp.tid()
    n = q.shape[1]
    speed = float(0.0)
    soft = float(0.0)
    violated = int(0)
    for j in range(n):
        v = wp.abs(qd[w, j] * v_scale[j])
        p = wp.abs((q[w, j] - p_mid[j]) * p_scale[j])
        speed += v
        soft += wp.max(v - SOFT_LIMIT, 0.0) / SOFT_LIMIT + wp.max(p - SOFT_LIMIT, 0.0) / SOFT_LIMIT
        if v > 1.0 or p > 1.0:
            violated = 1
    r = speed / float(n)
    term_sums[w, 0] = term_sums[w, 0] + r
    if penalty == 1:
        term_sums[w, 1] = term_sums[w, 1] - soft / float(n)
        r = r - soft / float(n)
    elif penalty == 2:
        term_sums[w, 1] = term_sums[w, 1] + float(violated)
        if violated == 1:
            r = 0.0
    reward[w] = r


@wp.kernel
def reach_shaping_kernel(reached: wp.array2d(dtype=wp.int32), action: wp.array2d(dtype=wp.float32),
                         min_distance: wp.array(dtype=wp.float32), bonus: float, action_weight: float,
                         braking_weight: float, first: int,
                         reward: wp.array(dtype=wp.float32), term_sums: wp.array2d(dtype=wp.float32)):
    """The reach shaping terms with a nonzero weight, added to the reward, in term columns first, first + 1, ..
    (min_distance: (W,), read only with a braking weight)."""
    w = wp.tid()
    column = first
    total = float(0.0)
    if bonus > 0.0:
        hits = int(0)
        for k in range(reached.shape[1]):
            hits += reached[w, k]
        r = bonus * float(hits)
        term_sums[w, column] = term_sums[w, column] + r
        total += r
        column += 1
    if action_weight > 0.0:
        largest = float(0.0)
        for j in range(action.shape[1]):
            a = action[w, j]
            if a != a:  # fail closed: an action that is not a number (never executed) is penalised in full
                largest = 1.0
            else:
                largest = wp.max(largest, wp.min(wp.abs(a), 1.0))
        x = wp.max(largest - ACTION_PENALTY_FROM, 0.0) / (1.0 - ACTION_PENALTY_FROM)
        r = action_weight * x * x
        term_sums[w, column] = term_sums[w, column] - r
        total -= r
        column += 1
    if braking_weight > 0.0:
        d = min_distance[w]
        x = float(1.0)  # fail closed: a distance that is not a number is penalised in full
        if d == d:
            x = wp.clamp((BRAKING_PENALTY_WITHIN - d) / BRAKING_PENALTY_WITHIN, 0.0, 1.0)
        r = braking_weight * x * x
        term_sums[w, column] = term_sums[w, column] - r
        total -= r
    reward[w] = reward[w] + total


@wp.kernel
def reach_penalty_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                         p_mid: wp.array(dtype=wp.float32), p_scale: wp.array(dtype=wp.float32),
                         v_scale: wp.array(dtype=wp.float32), terminated: wp.array(dtype=wp.int32), penalty: int,
                         reward: wp.array(dtype=wp.float32), term_sums: wp.array2d(dtype=wp.float32)):
    """The penalty baselines on the reach task: soft (limits beyond 50 %, collisions; terms 1 and 2) or hard
    (-1 on a violation; term 1 counts them)."""
    w = wp.tid()
    n = q.shape[1]
    soft = float(0.0)
    violated = terminated[w]
    for j in range(n):
        v = wp.abs(qd[w, j] * v_scale[j])
        p = wp.abs((q[w, j] - p_mid[j]) * p_scale[j])
        soft += wp.max(v - SOFT_LIMIT, 0.0) / SOFT_LIMIT + wp.max(p - SOFT_LIMIT, 0.0) / SOFT_LIMIT
        if v > 1.0 or p > 1.0:
            violated = 1
    if penalty == 1:
        term_sums[w, 1] = term_sums[w, 1] - soft / float(n)
        term_sums[w, 2] = term_sums[w, 2] - COLLISION_PENALTY * float(terminated[w])
        reward[w] = reward[w] - soft / float(n) - COLLISION_PENALTY * float(terminated[w])
    elif penalty == 2:
        term_sums[w, 1] = term_sums[w, 1] + float(violated)
        if violated == 1:
            reward[w] = -1.0


@wp.kernel
def backup_reward_kernel(action: wp.array2d(dtype=wp.float32), dist: wp.array3d(dtype=wp.float32),
                         terminated: wp.array(dtype=wp.int32), truncated: wp.array(dtype=wp.int32),
                         has_moving: int, reward: wp.array(dtype=wp.float32), term_sums: wp.array2d(dtype=wp.float32)):
    """Eq. 4.11 (terms 0-4: action, self, static, moving, bonus) at the step's end pose (the judge's last sample)."""
    w = wp.tid()
    n = action.shape[1]
    quiet = float(0.0)
    for j in range(n):
        m = action[w, j]
        if wp.isnan(m):
            m = 1.0  # fail closed: a component that is not a number (the mapping brakes that joint) counts as a corner
        quiet += m * m
    r_action = BACKUP_ACTION_WEIGHT * (1.0 - quiet / float(n))
    last = dist.shape[1] - 1
    terms = wp.vec3(0.0, 0.0, 0.0)
    for c in range(3):
        d = dist[w, last, c]
        if wp.isnan(d):
            d = 0.0  # fail closed: no reward for a distance that is not a number
        if c == 2 and has_moving == 0:
            d = 1.0e3
        x = wp.clamp(d / BACKUP_D_ONE[c], 0.0, 1.0)
        terms[c] = BACKUP_WEIGHTS[c] * x * x
    bonus = float(0.0)
    if terminated[w] != 0:
        bonus = -BACKUP_BONUS
    elif truncated[w] != 0:
        bonus = BACKUP_BONUS
    term_sums[w, 0] = term_sums[w, 0] + r_action
    for c in range(3):
        term_sums[w, 1 + c] = term_sums[w, 1 + c] + terms[c]
    term_sums[w, 4] = term_sums[w, 4] + bonus
    reward[w] = r_action + terms[0] + terms[1] + terms[2] + bonus

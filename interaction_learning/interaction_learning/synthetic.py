"""Small synthetic two-agent trials for tests, benchmarks and the smoke demo (the realistic
demonstration generator of the mocap pipeline is separate): the opponent performs one of several
attacks, each a distinct pattern over its angles; the controlled agent answers with a delayed,
behaviour-specific defence whose amplitude follows the attack's."""
import numpy as np


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def trial(behavior: int, rng, T=60, da=6, db=6, noise=0.02, n_behaviors=4):
    """One trial: opponent B (T, db) attack, controlled agent A (T, da) delayed defence."""
    onset = rng.uniform(0.15, 0.25)
    dur = rng.uniform(0.25, 0.35)
    t = np.linspace(0.0, 1.0, T)
    up = min_jerk((t - onset) / (dur / 2)) - min_jerk((t - onset - dur / 2 - 0.1) / (dur / 2))
    delay = 0.06
    up_a = min_jerk((t - onset - delay) / (dur / 2)) - min_jerk((t - onset - delay - dur / 2 - 0.1) / (dur / 2))
    amp = rng.uniform(0.9, 1.1)
    # Attack direction per behaviour: a distinct unit pattern over the opponent's angles.
    dirs_b = np.stack([np.cos(np.arange(db) * (k + 1) * 0.9 + k) for k in range(n_behaviors)])
    dirs_a = np.stack([np.sin(np.arange(da) * (k + 1) * 0.7 + 2 * k) for k in range(n_behaviors)])
    B = amp * up[:, None] * dirs_b[behavior][None] + noise * rng.normal(size=(T, db))
    A = amp * up_a[:, None] * dirs_a[behavior][None] + noise * rng.normal(size=(T, da))
    return A, B


def demos(n_behaviors=3, n_trials=4, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return {f"b{k}": [trial(k, rng, n_behaviors=max(n_behaviors, 4), **kw) for _ in range(n_trials)]
            for k in range(n_behaviors)}


CONTACT_JOINTS = ("pelvis", "left_shoulder", "right_shoulder", "right_hand")


def contact_pairs(distances=(0.8, 0.93, 1.07, 1.2, 0.87, 1.13), T=30, seed=0):
    """Two people in one world frame whose right hands meet half-way (the contact tests):
    the controlled person at the origin facing +x, the partner ``distance`` m away facing them;
    both hands rise from their rest (minimum jerk) to the meeting point (x = distance / 2, 1.1 m
    high) on frames [10, 20) and go back. Joints :data:`CONTACT_JOINTS`. In the partner's own
    frame the distance shows only in how far their hand reaches out; in the partner-relative
    channels directly. Returns [(A_world (T, 4, 3), B_world (T, 4, 3))]."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)
    w = min_jerk(np.minimum(t - 6, 23 - t) / 4.0)[:, None]      # 0 at rest, 1 on frames 10..19
    out = []
    for dist in distances:
        A = np.tile([[0, 0, 1.0], [0, 0.2, 1.4], [0, -0.2, 1.4], [0, 0, 0]], (T, 1, 1))
        B = A * [-1, -1, 1] + [dist, 0, 0]
        meet = np.array([0.5 * dist, 0.0, 1.1])
        A[:, 3] = [0.1, -0.25, 0.9] + w * (meet - [0.1, -0.25, 0.9])
        B[:, 3] = [dist - 0.1, 0.25, 0.9] + w * (meet - [dist - 0.1, 0.25, 0.9])
        A += rng.normal(0, 1e-3, A.shape)
        B += rng.normal(0, 1e-3, B.shape)
        out.append((A, B))
    return out

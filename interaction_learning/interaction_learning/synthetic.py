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

"""The NuiSI recordings as a live two-person sensor stream, for the teach tests."""
import numpy as np

from interaction_learning.importers import fill_missing, level_frame, nuisi

J = nuisi._J


def _levelled(pos, conf, t, forward=(0.0, 0.0, -1.0)):
    core = [J[n] for n in ("waist", "neck", "left_shoulder", "right_shoulder")]
    ok = np.all(conf[:, core] > 0, axis=1)
    R = level_frame(pos[ok], J["waist"], J["neck"], J["left_shoulder"], J["right_shoulder"], forward)
    p, _ = fill_missing(pos @ R.T, t, ~(conf > 0), nuisi.FALLBACK)
    return p


def place(p, x, yaw):
    """A levelled person (front = +x) standing at (x, 0) turned by ``yaw`` rad, in one frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    waist = np.median(p[:, J["waist"], :2], axis=0)
    q = p.copy()
    q[..., :2] -= waist
    return q @ R.T + np.array([x, 0.0, 0.0])


def rocket_scene(folder):
    """NuiSI v2 Rocket as one scene: (times s (N,), frame index (N,), {body id: (N, 10, 3)}):
    p2 (the demonstrator, the robot's part) 0.5 m in front of the robot facing away from it,
    p1 (the partner) 1.5 m further, facing p2 (frames synchronous, 29.4 Hz)."""
    out = {}
    for a in (1, 2):
        fi, t, pos, conf = nuisi.read_v2_text(f"{folder}/Rocket_p{a}.txt")
        out[a] = _levelled(pos, conf, t)
    bodies = {"7": place(out[2], 0.5, 0.0), "3": place(out[1], 2.0, np.pi)}
    return t - t[0], fi, bodies


def v1_scene(folder, interaction="handshake2", rate=15.0):
    """A NuiSI v1 interaction (two streams, irregular rates) resampled onto one grid at
    ``rate`` and placed as in :func:`rocket_scene`: (times, {body id: (N, 10, 3)})."""
    from interaction_learning.importers import resample_frames
    lev = {}
    for a in (1, 2):
        t, pos = nuisi._read_v1(f"{folder}/{interaction}_agent{a}.npz")
        missing = np.all(pos == 0.0, axis=2)
        p, _, _ = nuisi._to_level(pos, missing, t, forward=(0.0, 0.0, -1.0))
        lev[a] = (t, p)
    start = max(lev[1][0][0], lev[2][0][0])
    stop = min(lev[1][0][-1], lev[2][0][-1])
    grid = start + np.arange(int((stop - start) * rate)) / rate
    res = {a: resample_frames(lev[a][1], lev[a][0], grid) for a in (1, 2)}
    return grid - grid[0], {"7": place(res[2], 0.5, 0.0), "3": place(res[1], 2.0, np.pi)}

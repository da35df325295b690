"""The tuning grid and evaluate's cross-validation on a Dask cluster (a LocalCluster of two
worker processes on 127.0.0.1): the same choice and the same figures as a serial run, and a
clear error naming the address when the scheduler cannot be reached."""
import json
import socket

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")

from interaction_learning.contact import world_info  # noqa: E402
from interaction_learning.evaluation import Trial, evaluate  # noqa: E402
from interaction_learning.features import body_frame  # noqa: E402
from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs  # noqa: E402

RATE = 10.0
DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97)


@pytest.fixture(scope="module")
def scheduler():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def _trials():
    """Two behaviours of three pairs each, both people in one world frame (contact_pairs)."""
    out = []
    for k, (A, B) in enumerate(contact_pairs(DISTANCES)):
        if k % 2:
            A = A.copy()
            A[:, 3, 2] += 0.1 * np.sin(np.linspace(0, np.pi, len(A)))   # a second behaviour
        fa, fb = body_frame(A[0], CONTACT_JOINTS, B[0]), body_frame(B[0], CONTACT_JOINTS, A[0])
        out.append(Trial("lift" if k % 2 else "meet", fa.apply(A), fb.apply(B), f"t{k}",
                         f"pair{k // 2}", (2, len(A)),
                         world=world_info(fa, A, B, CONTACT_JOINTS, CONTACT_JOINTS)))
    return out


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_tuning_grid_on_the_cluster_chooses_as_serial(scheduler):
    from interaction_learning.tuning import InteractionModelCV
    demos, groups = {}, {}
    for t in _trials():
        demos.setdefault(t.behavior, []).append((t.A, t.B))
        groups.setdefault(t.behavior, []).append(t.group)
    lines = []
    kw = dict(grid={"n_components": [1, 3], "tau": [2, 5]}, max_folds=3)
    serial = InteractionModelCV("gmr", **kw).fit(demos, groups)
    dask = InteractionModelCV("gmr", scheduler=scheduler, progress=lines.append, **kw).fit(demos, groups)
    assert dask.cv_results_ == serial.cv_results_
    assert dask.best_params_ == serial.best_params_ and dask.best_score_ == serial.best_score_
    assert len({r["rmse_cm"] for r in serial.cv_results_}) == 4      # the points differ
    assert any(f"on the Dask scheduler {scheduler}" in line for line in lines)
    B = demos["meet"][0][1]
    assert np.array_equal(dask.run(B)[0], serial.run(B)[0])


def test_evaluate_on_the_cluster_gives_the_serial_figures(scheduler):
    """Every figure (overall, per behaviour, per fold, contact, the tuned choices) equal; only
    the seconds differ."""
    from interaction_learning.tuning import tuned_factories
    kw = dict(features="positions", group_by="group", contact=[("right_hand", "right_hand")],
              contact_model={"contact_threshold_m": 0.08}, params={"pm_im": {"n_states": 5}},
              factories=tuned_factories(["ridge"], grids={"ridge": {"alpha": [1.0, 100.0]}}))
    methods = ["pm_im", "ridge", "mean"]
    lines_s, lines_d = [], []
    serial = evaluate(_trials(), methods, progress=lines_s.append, **kw)
    on_cluster = evaluate(_trials(), methods, progress=lines_d.append, scheduler=scheduler, **kw)
    for res in (serial, on_cluster):
        res.pop("seconds")
    assert json.dumps(on_cluster, sort_keys=True, default=str) == json.dumps(serial, sort_keys=True,
                                                                          default=str)
    assert len(serial["folds"]) == 3 and "tuning" in serial["folds"][0]
    assert serial["methods"]["pm_im"]["contact"]["frames"] > 0
    assert "pm_im/no_contact" in serial["methods"]
    # the progress lines come back from the workers, in fold order
    strip = lambda ls: [line.split(" (")[0] for line in ls]  # noqa: E731  (without the seconds)
    assert strip(lines_d) == strip(lines_s)


def test_evaluate_cli_on_the_cluster_writes_the_serial_json(scheduler, tmp_path):
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.cli import evaluate as cli
    from interaction_learning.importers import PairRecording as Rec
    for k, (A, B) in enumerate(contact_pairs(DISTANCES)):
        write_trial_bag(tmp_path / "b" / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet",
                                                      f"pair{k // 2}", (0, len(A)),
                                                      np.arange(len(A)) / RATE, RATE))
    out = {}
    for name, extra in (("serial", []), ("dask", ["--dask-scheduler", scheduler])):
        path = tmp_path / f"{name}.json"
        assert cli.main([str(tmp_path / "b"), "--features", "positions", "--group-by", "group",
                         "--methods", "ppca_im", "mean", "--tau", "3", "--latent-dims", "2",
                         "--json", str(path), "--quiet"] + extra) == 0
        out[name] = json.loads(path.read_text())
    assert out["dask"] == out["serial"] and len(out["serial"]["folds"]) == 3


def test_an_unreachable_scheduler_is_one_line_naming_it(tmp_path, capsys):
    from interaction_learning.cli import train
    from interaction_learning.cluster import ClusterError, connect
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import PairRecording as Rec
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(ClusterError, match=f"cannot reach the Dask scheduler at {address}"):
        with connect(address, timeout=1.0):
            pass
    with pytest.raises(ClusterError, match="cannot reach the Dask scheduler at tcp://nonsense"):
        evaluate(_trials(), ["mean"], scheduler="tcp://nonsense:notaport")
    for k, (A, B) in enumerate(contact_pairs(DISTANCES[:4])):
        write_trial_bag(tmp_path / "b" / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet",
                                                      f"pair{k}", (0, len(A)),
                                                      np.arange(len(A)) / RATE, RATE))
    rc = train.main([str(tmp_path / "b"), "--features", "positions", "--algorithm", "pm_im",
                     "--tune", "--tune-grid", "n_states=3,4", "--dask-scheduler", address,
                     "--out", str(tmp_path / "m.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and f"cannot reach the Dask scheduler at {address}" in err
    assert "Traceback" not in err and not (tmp_path / "m.npz").exists()
    with pytest.raises(SystemExit):
        train.main([str(tmp_path / "b"), "--dask-scheduler", address, "--out", str(tmp_path / "n.npz")])
    assert "give --tune too" in capsys.readouterr().err

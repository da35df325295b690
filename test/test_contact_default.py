"""Contact on by default where it applies: when the demonstration bags share one world frame
(their info ``shared_frame``) and contain contact, ``train`` learns the contact model unless
told ``--no-contact-adapt`` and says so (which joints meet, on how many frames); otherwise it
says why it is off. ``evaluate`` follows the same default for the project's models."""
import json

import numpy as np
import pytest

from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs

RATE = 10.0
DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97)


def _write(folder, shared=True, meet=True):
    """contact_pairs as trial bags; ``meet=False``: the partner stands 1 m farther, so the
    hands never come within the radius."""
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import PairRecording as Rec
    contact = 0
    for k, (A, B) in enumerate(contact_pairs(DISTANCES)):
        if not meet:
            B = B + [1.0, 0.0, 0.0]
        j = CONTACT_JOINTS.index("right_hand")
        contact += int(np.sum(np.linalg.norm(A[:, j] - B[:, j], axis=1) <= 0.10))
        write_trial_bag(folder / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet",
                                              f"pair{k // 2}", (0, len(A)),
                                              np.arange(len(A)) / RATE, RATE, shared_frame=shared))
    return folder, contact


def _train(bags, out, *extra):
    from interaction_learning.cli import train
    return train.main([str(bags), "--features", "positions", "--algorithm", "ppca_im", "--tau",
                       "3", "--latent-dims", "2", "--out", str(out), *extra])


def test_train_learns_the_contact_model_by_default_and_says_so(tmp_path, capsys):
    from interaction_learning.model_io import load_library
    bags, contact = _write(tmp_path / "bags")
    assert contact >= 30
    assert _train(bags, tmp_path / "m.npz") == 0
    out = capsys.readouterr().out
    # which joints meet and on how many frames: the frames where the real hands are within
    # 10 cm, counted here from the recordings
    assert (f"contact model on: the bags share one world frame and the demonstrations contain "
            f"contact (meet: right_hand meets right_hand on {contact} frames); "
            f"--no-contact-adapt to leave it out") in out
    assert f"right_hand meets right_hand ({contact} contact frames)" in out
    lib, meta = load_library(tmp_path / "m.npz")
    assert lib.contact is not None and meta["feature_options"]["partner_relative"] is True
    # the same as asking for it
    assert _train(bags, tmp_path / "asked.npz", "--contact-adapt", "--quiet") == 0
    asked, _ = load_library(tmp_path / "asked.npz")
    np.testing.assert_array_equal(asked.contact.offsets_, lib.contact.offsets_)
    # told not to: no contact model, no partner-relative channels
    assert _train(bags, tmp_path / "plain.npz", "--no-contact-adapt") == 0
    assert "contact model" not in capsys.readouterr().out
    plain, meta = load_library(tmp_path / "plain.npz")
    assert plain.contact is None and "partner_relative" not in meta["feature_options"]


@pytest.mark.parametrize("shared, meet, why", [
    (False, True, "contact model off: 6 of 6 bags do not have both people in one world frame "
                  "(their info says shared_frame false), e.g. "),
    (True, False, "contact model off: no contact in the demonstrations (no controlled joint "
                  "within 0.1 m of a partner joint in at least half of a behaviour's "
                  "demonstrations)"),
])
def test_train_says_why_the_contact_model_is_off(tmp_path, capsys, shared, meet, why):
    from interaction_learning.model_io import load_library
    bags, _ = _write(tmp_path / "bags", shared=shared, meet=meet)
    assert _train(bags, tmp_path / "m.npz") == 0
    out = capsys.readouterr().out
    assert f"[train] {why}" in out and "contact model on" not in out
    lib, meta = load_library(tmp_path / "m.npz")
    assert lib.contact is None and "partner_relative" not in meta["feature_options"]
    # an explicit --contact-adapt on bags without one frame stays an error
    if not shared:
        assert _train(bags, tmp_path / "x.npz", "--contact-adapt") == 2
        assert "not in one world frame" in capsys.readouterr().err


def test_angle_features_say_why_it_is_off(tmp_path, capsys):
    from interaction_learning.cli import train
    from conftest import REPO
    assert train.main([str(REPO / "bags" / "handover"), "--algorithm", "ppca_im", "--tau", "5",
                       "--out", str(tmp_path / "a.npz")]) == 0
    assert "[train] contact model off: angle features" in capsys.readouterr().out


def test_evaluate_follows_the_same_default(tmp_path, capsys):
    from interaction_learning.cli import evaluate
    bags, _ = _write(tmp_path / "bags")
    base = [str(bags), "--features", "positions", "--group-by", "group", "--methods", "ppca_im",
            "ridge", "--tau", "3", "--latent-dims", "2"]
    res = {}
    for name, extra in (("default", []), ("asked", ["--contact-adapt"]), ("off", ["--no-contact-adapt"])):
        assert evaluate.main(base + extra + ["--json", str(tmp_path / f"{name}.json")]) == 0
        res[name] = json.loads((tmp_path / f"{name}.json").read_text())["methods"]
        out = capsys.readouterr().out
        assert ("[evaluate] contact model on" in out) == (name == "default")
    assert set(res["default"]) == {"ppca_im", "ppca_im/no_contact", "ridge"} == set(res["asked"])
    assert res["default"] == res["asked"]
    assert set(res["off"]) == {"ppca_im", "ridge"}
    assert res["default"]["ppca_im/no_contact"]["rmse_cm"] == pytest.approx(res["off"]["ppca_im"]["rmse_cm"])
    assert res["default"]["ridge"] == res["off"]["ridge"]
    # bags without one frame: off, and said why
    far, _ = _write(tmp_path / "own", shared=False)
    assert evaluate.main([str(far)] + base[1:] + ["--quiet", "--json", str(tmp_path / "own.json")]) == 0
    assert set(json.loads((tmp_path / "own.json").read_text())["methods"]) == {"ppca_im", "ridge"}
    assert evaluate.main([str(far)] + base[1:]) == 0
    assert "[evaluate] contact model off: 6 of 6 bags do not have both people" in capsys.readouterr().out

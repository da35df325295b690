"""Task-space contact on the live path (issue 20): ``train --contact-adapt`` writes the contact
model into the model file, the live pipeline computes the partner-relative channels from the
partner's frame in the robot's (static transform or /tf), online equals offline."""
import numpy as np
import pytest

from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs

RATE = 10.0
TRAIN_DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27)
TEST_DISTANCES = (0.8, 1.0, 1.18)


def _write_bags(folder, distances, seed=0, shared=True):
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import Trial as Rec
    for k, (A, B) in enumerate(contact_pairs(distances, seed=seed)):
        write_trial_bag(folder / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet", f"m{k}",
                                              (0, len(A)), np.arange(len(A)) / RATE, RATE,
                                              shared_frame=shared))
    return folder


@pytest.fixture(scope="module")
def meet_models(tmp_path_factory):
    """ppca_im trained by ``train`` on the synthetic ``meet`` bags, with and without
    ``--contact-adapt`` (both in plain body-frame metres, so the contact model is the only
    difference)."""
    from interaction_learning.cli import train
    tmp = tmp_path_factory.mktemp("meet")
    bags = _write_bags(tmp / "bags", TRAIN_DISTANCES)
    common = [str(bags), "--features", "positions", "--algorithm", "ppca_im", "--tau", "3",
              "--latent-dims", "2", "--quiet"]
    paths = {"plain": tmp / "plain.npz", "contact": tmp / "contact.npz"}
    assert train.main(common + ["--no-rest-relative", "--no-size-normalised",
                                "--out", str(paths["plain"])]) == 0
    assert train.main(common + ["--contact-adapt", "--contact-radius", "0.05",
                                "--out", str(paths["contact"])]) == 0
    return paths


def _reach(pred, A, B, radius=0.05):
    """Reach figures (contact.ContactAccumulator) of body-frame predictions on one recording."""
    from interaction_learning.contact import ContactAccumulator, contact_trial, world_info
    from interaction_learning.features import body_frame
    world = world_info(body_frame(A[0], CONTACT_JOINTS, B[0]), A, B, CONTACT_JOINTS, CONTACT_JOINTS)
    acc = ContactAccumulator(1)
    j = CONTACT_JOINTS.index("right_hand")
    acc.add(contact_trial(pred, world, [(j, j)], slice(0, len(A)), radius, RATE))
    return acc


def _offline_B(A, B, partner_relative):
    from interaction_learning.features import body_frame, position_features, with_partner_relative
    fa = body_frame(A[0], CONTACT_JOINTS, B[0])
    Bf, _ = position_features(B, CONTACT_JOINTS, A)
    return with_partner_relative(Bf, fa, B) if partner_relative else Bf


def test_train_contact_adapt_model_file_adapts(meet_models):
    """The model file of ``train --contact-adapt`` carries the ContactModel (pairs found without
    joint names, partner_relative and the controlled height recorded); its library's predict on
    partners at new distances reaches their hand where the same model without it does not."""
    from interaction_learning.model_io import load_library
    plain, pmeta = load_library(meet_models["plain"])
    lib, meta = load_library(meet_models["contact"])
    assert lib.contact is not None and plain.contact is None
    assert meta["feature_options"]["partner_relative"] is True
    assert meta["feature_options"]["controlled_height"] == pytest.approx(1.0, abs=0.01)
    assert pmeta.get("feature_options", {}) in ({}, None)
    assert [(d["controlled"], d["partner"]) for d in lib.contact.describe(
        meta["joint_names_a"], meta["joint_names_b"])] == [("right_hand", "right_hand")]
    from interaction_learning.contact import ContactAccumulator
    accs = {k: ContactAccumulator(1) for k in ("plain", "contact")}
    for A, B in contact_pairs(TEST_DISTANCES, seed=5):
        for name, library, rel in (("plain", plain, False), ("contact", lib, True)):
            pred = library.predict(_offline_B(A, B, rel))["mean"]
            accs[name].parts[0] += _reach(pred, A, B).parts[0]
    s = {k: a.summary() for k, a in accs.items()}
    assert s["plain"]["frames"] == s["contact"]["frames"] >= 30
    # measured (radius 5 cm, 30 contact frames): reach 100 % / median miss 0.06 cm with the
    # contact model, 60 % / 4.0 cm without (one of the 3 partners never reached)
    assert s["contact"]["reach_rate"] >= 0.95 and s["plain"]["reach_rate"] <= 0.7
    assert s["contact"]["median_miss_cm"] < 1.0 < s["plain"]["median_miss_cm"]
    assert s["contact"]["never_reached"] == 0 < s["plain"]["never_reached"]


def test_train_contact_errors_are_one_line(tmp_path, capsys):
    from interaction_learning.cli import train
    nuisi_like = _write_bags(tmp_path / "own", TRAIN_DISTANCES[:2], shared=False)
    base = ["--features", "positions", "--out", str(tmp_path / "m.npz")]
    assert train.main([str(nuisi_like), "--contact-adapt"] + base) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not in one world frame" in err[0] and "m0" in err[0]
    assert not (tmp_path / "m.npz").exists()
    for argv, words in (([str(nuisi_like), "--contact-adapt", "--out", str(tmp_path / "m.npz")],
                         "need --features positions"),
                        ([str(nuisi_like), "--contact-adapt", "--rest-relative"] + base,
                         "cannot be combined with --rest-relative"),
                        ([str(nuisi_like), "--contact-radius", "0.2"] + base,
                         "give --contact-adapt too")):
        with pytest.raises(SystemExit):
            train.main(argv)
        assert words in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train.main(["--help"])
    out = capsys.readouterr().out
    assert "--contact-adapt" in out and "--contact-radius" in out and "--partner-relative" in out

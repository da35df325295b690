"""Task-space contact (issue 20): the contact metric on constructed cases with known answers,
``evaluate --contact`` and its one-line errors, contact discovery, the contact-aware response
online == offline, and its model-file round trip."""
import json

import numpy as np
import pytest

from interaction_learning.contact import (ContactAccumulator, contact_trial, parse_pair,
                                          resolve_pairs, world_info)
from interaction_learning.evaluation import Trial, evaluate
from interaction_learning.features import body_frame

RATE = 10.0
NAMES = ("pelvis", "left_shoulder", "right_shoulder", "right_hand")


def _pair(T=30, reach=(10, 20), shift=0.0, seed=0):
    """Controlled person at the origin facing +x, partner at x = 1 m facing -x. The controlled
    right hand moves from its rest to exactly the partner's hand (held at x = 0.5 m, 1.1 m high)
    on frames ``reach`` and back; ``shift`` moves the partner sideways (y) in the world."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)
    A = np.zeros((T, 4, 3))
    A[:, 0] = [0, 0, 1.0]
    A[:, 1] = [0, 0.2, 1.4]
    A[:, 2] = [0, -0.2, 1.4]
    B = A.copy() * [-1, -1, 1] + [1.0, 0, 0]          # mirrored, 1 m in front
    B[:, :, 1] += shift
    target = np.array([0.5, shift, 1.1])
    B[:, 3] = target
    rest = np.array([0.1, -0.25, 0.9])
    w = np.clip(np.minimum(t - reach[0] + 4, reach[1] + 3 - t) / 4.0, 0, 1)[:, None]
    A[:, 3] = rest + w * (target - rest) + rng.normal(0, 1e-4, (T, 3)) * (w < 1)
    return A, B


def _trial(A, B, name="t", behavior="shake"):
    fa = body_frame(A[0], NAMES, B[0])
    fb = body_frame(B[0], NAMES, A[0])
    return Trial(behavior, fa.apply(A), fb.apply(B), name, name, None,
                 world=world_info(fa, A, B, NAMES, NAMES))


def _summary(pred, tr, radius=0.10):
    acc = ContactAccumulator(1)
    acc.add(contact_trial(pred, tr.world, resolve_pairs([("right_hand", "right_hand")], tr.world),
                          tr.active_slice(), radius, RATE))
    return acc.summary()


def test_metric_exact_reach_and_15cm_miss():
    A, B = _pair()
    tr = _trial(A, B)
    s = _summary(tr.A, tr)                     # the recorded response itself
    assert s["frames"] == 10 and s["reach_rate"] == 1.0
    assert s["median_miss_cm"] < 5.0 and s["onset_lag_s"] == 0.0 and s["never_reached"] == 0
    # The same response 15 cm to the side: never within 10 cm, the miss is 15 cm when touching.
    miss = tr.world["A_frame"].inverse(tr.A)
    miss[:, 3, 1] += 0.15
    s15 = _summary(tr.world["A_frame"].apply(miss), tr)
    assert s15["frames"] == s["frames"] and s15["reach_rate"] == 0.0
    assert s15["median_miss_cm"] == pytest.approx(15.0, abs=0.01)
    assert s15["never_reached"] == 1 and s15["episodes"] == 1 and s15["onset_lag_s"] is None
    # Late by 3 frames: the onset lag is 0.3 s.
    late = np.vstack([np.repeat(tr.A[:1], 3, 0), tr.A[:-3]])
    assert _summary(late, tr)["onset_lag_s"] == pytest.approx(0.3)


def test_metric_uses_the_world_not_the_body_frame():
    """The partner stands 30 cm to the side: the body-frame response of a pair where the partner
    stood straight ahead misses once mapped back to the world."""
    A, B = _pair()
    A2, B2 = _pair(shift=0.3)
    tr2 = _trial(A2, B2)
    ahead = _trial(A, B)
    s = _summary(ahead.A, tr2)
    assert s["reach_rate"] == 0.0 and s["median_miss_cm"] > 10.0


def test_evaluate_contact_json_and_errors():
    trials = [_trial(*_pair(reach=(10 + k, 20 + k), seed=k), name=f"t{k}") for k in range(4)]
    res = evaluate(trials, ["mean"], features="positions", contact=[("right_hand", "right_hand")])
    c = res["methods"]["mean"]["contact"]
    assert set(c) >= {"frames", "reach_rate", "median_miss_cm", "mean_miss_cm", "onset_lag_s",
                      "never_reached"}
    assert c["frames"] == 40 and c["reach_rate"] == 0.0 and c["never_reached"] == 4
    assert res["per_behavior"]["mean"]["shake"]["contact"]["frames"] == c["frames"]
    with pytest.raises(ValueError, match="controlled joint 'RightHnd' is not in t0"):
        evaluate(trials, ["mean"], features="positions", contact=[("RightHnd", "right_hand")])
    trials[1].world = None
    with pytest.raises(ValueError, match="not in one world frame"):
        evaluate(trials, ["mean"], features="positions", contact=[("right_hand", "right_hand")])
    with pytest.raises(ValueError, match="CONTROLLED_JOINT:PARTNER_JOINT"):
        parse_pair("right_hand")


def test_evaluate_cli_contact_errors_are_one_line(tmp_path, capsys):
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.cli import evaluate as cli
    from interaction_learning.importers import PairRecording as Rec
    A, B = _pair()
    for shared in (True, False):
        for k in range(2):
            rec = Rec(B, A, NAMES, NAMES, "shake", f"g{k}", (0, len(A)), np.arange(len(A)) / RATE,
                      RATE, shared_frame=shared)
            write_trial_bag(tmp_path / f"s{int(shared)}" / f"b{k}", rec)
    out = tmp_path / "c.json"
    assert cli.main([str(tmp_path / "s1"), "--features", "positions", "--methods", "mean",
                     "--contact", "right_hand:right_hand", "--json", str(out), "--quiet"]) == 0
    c = json.loads(out.read_text())["methods"]["mean"]["contact"]
    # the mean pose never brings the hand to the partner's: 2 episodes, never reached
    assert c["frames"] == 2 * 10 and c["episodes"] == 2 and c["never_reached"] == 2
    assert c["reach_rate"] == 0.0 and c["median_miss_cm"] > 20.0
    capsys.readouterr()
    assert cli.main([str(tmp_path / "s0"), "--features", "positions", "--methods", "mean",
                     "--contact", "right_hand:right_hand", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not in one world frame" in err and "NuiSI" in err
    assert cli.main([str(tmp_path / "s1"), "--features", "positions", "--methods", "mean",
                     "--contact", "right_hand:hand", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "partner joint 'hand'" in err and "right_hand" in err
    assert cli.main([str(tmp_path / "s1"), "--methods", "mean", "--contact",
                     "right_hand:right_hand", "--quiet"]) == 2
    assert "--features positions" in capsys.readouterr().err


# -- contact-aware response ------------------------------------------------------------------
def _synthetic(behavior="handover", n=4, seed=0):
    """Synthetic pairs (demonstrations.py) in one world frame, with partner-relative B."""
    from interaction_learning import skeleton as sk
    from interaction_learning.demonstrations import generate_trial, world_positions
    from interaction_learning.features import position_features, with_partner_relative
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        opp, dem = world_positions(generate_trial(behavior, rng, rate=10.0))
        A, fa = position_features(dem, sk.JOINTS, opp)
        B, _ = position_features(opp, sk.JOINTS, dem)
        out.append((A, with_partner_relative(B, fa, opp)))
    return out


def test_contact_model_former_radius_keyword_is_the_threshold_with_a_warning():
    from interaction_learning.contact import ContactModel
    with pytest.warns(DeprecationWarning, match="contact_threshold_m"):
        cm = ContactModel(radius=0.35)
    assert cm.contact_threshold_m == 0.35 and cm.get_params()["contact_threshold_m"] == 0.35


def test_contact_discovery_on_the_synthetic_handover():
    from interaction_learning import skeleton as sk
    from interaction_learning.contact import ContactModel
    demos = {"handover": _synthetic()}
    cm = ContactModel(contact_threshold_m=0.35).fit(demos)
    found = cm.describe(sk.JOINTS, sk.JOINTS)
    # the taker's right hand meets the giver's right hand (33 cm apart: right hands of two
    # people facing each other are on opposite sides), nothing else within 35 cm
    assert [(d["controlled"], d["partner"]) for d in found] == [("RightHand", "RightHand")]
    assert 0.28 < np.linalg.norm(cm.offsets_[0]) < 0.35 and 0.0 < cm.priors_[0] < 0.3
    # on the contact frames the phase is high, at rest (first frame) low
    B = demos["handover"][0][1]
    w = cm.phase_track(B, demos["handover"][0][0], 0)[:, 0]
    assert w[0] < 0.05 and w.max() > 0.5
    assert ContactModel(contact_threshold_m=0.10).fit(demos).describe() == []


@pytest.fixture(scope="module")
def contact_library():
    from interaction_learning.contact import ContactModel
    from interaction_learning.library import InteractionLibrary
    demos = {"handover": _synthetic(n=4), "high_five": _synthetic("high_five", n=3, seed=1)}
    lib = InteractionLibrary("ppca_im", tau=5, n_components=3,
                             contact=ContactModel(contact_threshold_m=0.35)).fit(demos)
    # the interaction model itself sees the partner in their own frame (the first half of B)
    own = {h: [(A, B[:, : B.shape[1] // 2]) for A, B in ts] for h, ts in demos.items()}
    plain = InteractionLibrary("ppca_im", tau=5, n_components=3).fit(own)
    return lib, plain, _synthetic(n=1, seed=7)[0][1]


def test_contact_online_equals_offline_and_adapts(contact_library):
    lib, plain, B = contact_library
    off = lib.predict(B)
    on = lib.online()
    steps = np.array([on.step(b).mean for b in B])
    np.testing.assert_array_equal(steps, off["mean"])
    base = plain.predict(B[:, : B.shape[1] // 2])
    np.testing.assert_array_equal(base["selected"], off["selected"])
    np.testing.assert_allclose(lib.contact.adapt_all(base["mean"], B, base["selected"],
                                                     base["variance"]),
                               off["mean"], atol=1e-12)
    moved = np.abs(off["mean"] - base["mean"]).reshape(len(B), -1, 3).max(axis=(0, 2))
    from interaction_learning import skeleton as sk
    assert set(np.flatnonzero(moved > 1e-9)) == {sk.JOINTS.index("RightHand")}


def test_contact_model_file_round_trip(contact_library, tmp_path):
    from interaction_learning import skeleton as sk
    from interaction_learning.model_io import ModelFileError, load_library, save_library
    lib, _, B = contact_library
    path = tmp_path / "m.npz"
    with pytest.raises(ValueError, match="partner_relative"):
        save_library(path, lib, sk.JOINTS, sk.JOINTS * 2, 10.0, features="positions")
    meta = save_library(path, lib, sk.JOINTS, sk.JOINTS, 10.0, features="positions",
                        feature_options={"partner_relative": True})
    assert meta["feature_options"] == {"partner_relative": True} and "contact" in meta
    lib2, meta2 = load_library(path)
    assert meta2["contact"]["params"]["radius"] == 0.35
    assert lib2.contact.contact_threshold_m == 0.35          # the file's "radius", renamed
    np.testing.assert_array_equal(lib2.predict(B)["mean"], lib.predict(B)["mean"])
    # a broken contact array is one ModelFileError naming it
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["contact/covs"] = -arrays["contact/covs"]
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(ModelFileError, match="contact/covs"):
        load_library(bad)
    # feature_options are validated: an unknown option or a wrong type is refused
    arrays = {k: v for k, v in arrays.items() if k != "contact/covs"}
    import json as js
    meta = js.loads(bytes(arrays["meta"]).decode())
    meta["feature_options"] = {"partner_relative": "yes"}
    arrays["meta"] = np.frombuffer(js.dumps(meta).encode(), dtype=np.uint8)
    np.savez(bad, **arrays)
    with pytest.raises(ModelFileError, match="partner_relative must be true or false"):
        load_library(bad)


# -- at the robot ------------------------------------------------------------------------------
def test_partner_to_robot_transform_and_reach():
    from nao_retarget import nao_model as nm
    from nao_retarget.contact_target import contact_override, into_reach, parse_transform, to_robot
    R, t = parse_transform([1.0, 0.2, 0.6, 0.0, 0.0, 1.0, 0.0])      # 180 deg about z
    np.testing.assert_allclose(to_robot([0.5, 0.0, 0.0], (R, t)), [0.5, 0.2, 0.6], atol=1e-12)
    with pytest.raises(ValueError, match="7 finite numbers"):
        parse_transform([0, 0, 0, 0, 0, 1])
    with pytest.raises(ValueError, match="not unit length"):
        parse_transform([0, 0, 0, 0, 0, 0, 0])
    far = into_reach(np.array([1.0, -0.1, 0.1]))
    assert np.linalg.norm(far - nm.LIMB_ROOTS["right_hand"]) == pytest.approx(
        0.95 * nm.LIMB_LENGTHS["arm"])
    tg = {"right_hand": (np.zeros(3), None), "left_hand": (np.ones(3), None)}
    assert contact_override(tg, far, 0.0) is tg
    half = contact_override(tg, np.array([0.1, -0.1, 0.05]), 0.5)
    np.testing.assert_allclose(half["right_hand"][0], [0.05, -0.05, 0.025])
    assert half["left_hand"] is tg["left_hand"]


@pytest.mark.slow
def test_kth_giver_in_front_of_the_simulated_nao():
    """The KTH giver, scaled to face the 58 cm NAO and seen through a sensor frame, hands over:
    on the contact frames the NAO's right hand is within 3 cm of its contact target (the giver's
    hand pulled into reach) and within the scaled contact radius of the giver's hand; no fall."""
    from conftest import shared_path
    from studies.contact_replay import replay_kth_contact
    shared = shared_path("mocap", "kth_handover", "handover_sample").parent.parent.parent
    out = replay_kth_contact(shared)
    out["sim"].close()
    assert out["frames"] >= 5 and not out["fell"]
    assert out["within_3cm"] >= 0.9 and out["within_radius"] >= 0.9
    assert out["balance"]["min_support_margin_cm"] > 0


def test_retarget_node_meets_the_partners_hand(ros_context):
    """retarget with contact_radius: a partner skeleton (Skeleton3D, through partner_to_robot)
    whose right hand is 6 cm from the response's own hand target pulls the balance IK's hand
    onto it; with contact_radius 0 the hand stays on the response's target; a skeleton without a
    hand is dropped, the node keeps running."""
    from geometry_msgs.msg import Point
    from rclpy.parameter import Parameter
    from interaction_msgs.msg import InteractionResponse, Skeleton3D
    from nao_retarget.contact_target import to_robot
    from nao_retarget.nodes.retarget import RetargetNode
    names = [f"{j}.{a}" for j in NAMES for a in "xyz"]
    pose = np.array([[0, 0, 0], [0, 0.2, 0.4], [0, -0.2, 0.4], [0.45, -0.2, 0.35]])   # reach out
    transform = [0.5, 0.0, 0.3, 0.0, 0.0, 1.0, 0.0]          # a sensor 0.5 m ahead, facing NAO
    ends = {}
    for radius in (0.0, 0.1):
        node = RetargetNode(context=ros_context, parameter_overrides=[
            Parameter("contact_radius", value=radius), Parameter("partner_to_robot", value=transform)])
        try:
            m = InteractionResponse(joint_names=names, positions=pose.ravel().tolist())
            targets, _ = node._targets_of(m)
            goal = targets["right_hand"][0] + [0.0, 0.06, 0.0]   # 6 cm to the robot's left
            R_inv = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])     # robot -> sensor
            in_sensor = (goal - np.array(transform[:3])) @ R_inv.T
            np.testing.assert_allclose(to_robot(in_sensor, transform), goal, atol=1e-12)
            node.on_partner(Skeleton3D(joint_names=["head"], positions=[Point()]))   # dropped
            sk3 = Skeleton3D(joint_names=["pelvis", "right_hand"],
                             positions=[Point(x=0.0, y=0.0, z=0.0),
                                        Point(x=float(in_sensor[0]), y=float(in_sensor[1]),
                                              z=float(in_sensor[2]))])
            for k in range(20):
                node.on_partner(sk3)
                m.header.stamp.sec, m.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000
                node.on_response(m)
            pl = node.balance_ik.placements()
            hand = pl["right_hand"][0] - [pl["torso"][0][0], pl["torso"][0][1],
                                          node.balance_ik._h_prev]
            ends[radius] = (np.linalg.norm(hand - goal), node.contact.weight)
            bad = node.set_parameters([Parameter("partner_to_robot", value=[0.0] * 7)])[0]
            assert not bad.successful and "not unit length" in bad.reason
            assert not node.set_parameters([Parameter("contact_radius", value=-1.0)])[0].successful
            assert node.set_parameters([Parameter("contact_radius", value=0.2)])[0].successful
            assert node.contact.override_radius_m == 0.2
        finally:
            node.destroy_node()
    assert ends[0.1][1] == 1.0 and ends[0.0][1] == 0.0
    assert ends[0.1][0] < 0.02 and ends[0.0][0] > 0.04


def test_evaluate_with_the_contact_model_meets_a_partner_standing_elsewhere():
    """The partner stands 0.8-1.2 m away and the hands meet half-way (synthetic.contact_pairs):
    with the contact model pm_im's hand meets the partner's (radius 5 cm) where without it it
    misses on some frames, and the whole-body RMSE is no worse."""
    from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs
    trials = []
    for k, (A, B) in enumerate(contact_pairs((0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27))):
        fa, fb = body_frame(A[0], CONTACT_JOINTS, B[0]), body_frame(B[0], CONTACT_JOINTS, A[0])
        trials.append(Trial("meet", fa.apply(A), fb.apply(B), f"d{k}", f"d{k}",
                            world=world_info(fa, A, B, CONTACT_JOINTS, CONTACT_JOINTS)))
    kw = dict(features="positions", contact=[("right_hand", "right_hand")], reach_radius_m=0.05,
              params={"pm_im": {"n_states": 6}})
    plain = evaluate(trials, ["pm_im"], **kw)["methods"]["pm_im"]
    adapted = evaluate(trials, ["pm_im"], contact_model={"contact_threshold_m": 0.05}, **kw)["methods"]["pm_im"]
    assert adapted["contact"]["frames"] == plain["contact"]["frames"] >= 80
    assert adapted["contact"]["reach_rate"] >= 0.9 > plain["contact"]["reach_rate"]
    assert adapted["contact"]["median_miss_cm"] < 1.0 < plain["contact"]["median_miss_cm"]
    # no worse within 1 %: the contact phase's onset follows the frame's own evidence, which
    # pulls the hand on the frame before contact (needed by the robot's arm, contact_sim);
    # on this constructed set, where the model alone is at 1.6 cm, that costs 0.01 cm
    assert adapted["rmse_cm"] <= 1.01 * plain["rmse_cm"]


def test_evaluate_cli_contact_adapt(tmp_path):
    """``evaluate --contact-adapt`` from bags (synthetic.contact_pairs written as trial bags)."""
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.cli import evaluate as cli
    from interaction_learning.importers import PairRecording as Rec
    from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs
    for k, (A, B) in enumerate(contact_pairs((0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27))):
        write_trial_bag(tmp_path / "b" / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet",
                                                      f"m{k}", (0, len(A)), np.arange(len(A)) / RATE,
                                                      RATE))
    figs = {}
    for key, flag in ((0, ["--no-contact-adapt"]), (1, ["--contact-adapt"])):
        out = tmp_path / f"c{key}.json"
        assert cli.main([str(tmp_path / "b"), "--features", "positions", "--methods", "ppca_im",
                         "--tau", "3", "--latent-dims", "2", "--contact", "right_hand:right_hand",
                         "--reach-radius", "0.05", "--json", str(out), "--quiet"] + flag) == 0
        figs[key] = json.loads(out.read_text())["methods"]["ppca_im"]
    assert figs[1]["contact"]["reach_rate"] >= 0.9 > figs[0]["contact"]["reach_rate"]
    assert figs[1]["rmse_cm"] <= figs[0]["rmse_cm"]


def test_contact_with_a_lookahead_meets_the_partner_ahead(contact_library):
    """With a lookahead of k frames the contact model meets the partner's hand where it will be
    k frames later (its partner-relative channels extrapolated at their last velocity), the
    same answer as adapting the model's k-ahead response to that extrapolated frame."""
    lib, _, B = contact_library
    k = 2.0
    on = lib.online()
    on.frames_ahead = k
    half = B.shape[1] // 2
    bare = lib.online()
    bare.frames_ahead = k
    contact, bare.contact = bare.contact, None
    state = contact.initial_state()
    for t, b in enumerate(B):
        r = on.step(b)
        raw = bare.step(b)
        np.testing.assert_array_equal(r.model_mean, raw.mean)
        ahead = b.copy()
        if t:
            ahead[half:] = b[half:] + k * (b[half:] - B[t - 1, half:])
        want = contact.adapt(raw.mean, ahead, raw.selected, raw.variance, state=state)
        np.testing.assert_allclose(r.mean, want, atol=1e-12)
    # offline predict with the lookahead is the same stream
    np.testing.assert_allclose(lib.predict(B, frames_ahead=k)["mean"][-1], r.mean, atol=1e-12)

"""Every command-line tool checks its arguments before any long work and answers a bad one with
one line and exit code 2 (or 1), never a traceback (issue 13, defect 6)."""
import contextlib
import io
import subprocess
import time

import numpy as np
import pytest

from conftest import MARTIAL_ARTS
from interaction_bringup.processes import executable

BAG = str(MARTIAL_ARTS / "kick_left_low_00")


def _run(main, argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def _mains():
    from interaction_learning.cli import (bag_reindex, benchmark, bvh_to_bag, evaluate,
                                          make_sample_bags, synthetic_demo, train)
    from interaction_learning.nodes import bag_record, bag_replay, hri_body_stream
    from nao_retarget import export_models
    from studies import graph_latency, ik_bench, sim_benchmark
    return {"train": train.main, "evaluate": evaluate.main, "bvh_to_bag": bvh_to_bag.main,
            "make_sample_bags": make_sample_bags.main, "synthetic_demo": synthetic_demo.main,
            "benchmark": benchmark.main, "bag_replay": bag_replay.main, "bag_record": bag_record.main,
            "bag_reindex": bag_reindex.main, "sim_benchmark": sim_benchmark.main,
            "export_models": export_models.main, "ik_bench": ik_bench.main,
            "graph_latency": graph_latency.main,
            "hri_body_stream": hri_body_stream.main}


def _bad_sets(tmp):
    """(tool, argv, words the message must contain)."""
    (tmp / "a_file").write_text("x")
    out = str(tmp / "m.npz")
    sets = [("train", [BAG, "--out", out, "--rate", r], "--rate") for r in ("0", "-5", "nan", "1e6", "inf")]
    sets += [("train", [BAG, "--out", out, "--iterations", i], "n_iter") for i in ("0", "-1")]
    sets += [("train", [BAG, "--out", str(tmp), ], "is a directory"),
             ("train", [BAG, "--out", "/proc/reliab_model.npz"], "cannot write"),
             ("train", [BAG, "--out", str(tmp / "a_file" / "m.npz")], "not a folder"),
             ("train", [BAG, "--out", out, "--hysteresis", "-1"], "hysteresis"),
             ("train", [BAG, "--out", out, "--states", "0"], "n_states"),
             ("train", [BAG, "--out", out, "--max-abs-angle", "-1"], "--max-abs-angle"),
             ("train", ["--out", out], "give bags"),
             ("train", [str(tmp / "no_such_bag"), "--out", out], "no_such_bag"),
             ("evaluate", [BAG, "--rate", "0"], "--rate"),
             ("evaluate", [BAG, "--states", "-3"], "--states"),
             ("evaluate", [BAG, "--window", "0"], "--window"),
             ("evaluate", [BAG, "--json", str(tmp)], "is a directory"),
             ("bvh_to_bag", ["a.bvh", "b.bvh", "--behavior", "x", "--out", str(tmp / "a_file")], "not a folder"),
             ("bvh_to_bag", ["a.bvh", "b.bvh", "--behavior", "x", "--out", str(tmp / "o"),
                             "--skip-frames", "-1"], "--skip-frames"),
             ("bvh_to_bag", ["a.bvh", "b.bvh", "--behavior", "x", "--out", str(tmp / "o"),
                             "--demonstrator-delay", "nan"], "--demonstrator-delay"),
             ("make_sample_bags", ["--out", str(tmp / "s"), "--trials", "0"], "--trials"),
             ("make_sample_bags", ["--out", str(tmp / "s"), "--rate", "inf"], "--rate"),
             ("synthetic_demo", ["--behaviors", "0"], "--behaviors"),
             ("benchmark", ["--json", str(tmp)], "is a directory"),
             ("graph_latency", ["--graph", str(tmp / "none.npz")], "no such model file"),
             ("graph_latency", ["--graph", str(tmp / "a_file"), "--graph-bag",
                            str(tmp / "nobag")], "no such bag folder"),
             ("bag_replay", [BAG, "--rate", "0"], "--rate"),
             ("bag_replay", [BAG, "--rate", "nan"], "--rate"),
             ("bag_replay", [BAG, "--delay", "-1"], "--delay"),
             ("bag_replay", [BAG, "--remap", "nonsense"], "FROM:=TO"),
             ("bag_replay", [str(tmp / "no_bag")], "no_bag"),
             ("bag_record", ["/x", "--out", str(tmp / "r"), "--duration", "nan"], "--duration"),
             ("bag_record", ["/x", "--out", str(tmp / "r"), "--flush-period", "0"], "--flush-period"),
             ("bag_record", ["/x", "--out", str(tmp)], "exists"),
             ("bag_record", ["--out", str(tmp / "r")], "or --all"),
             ("bag_record", ["/x", "--all", "--out", str(tmp / "r")], "or --all"),
             ("bag_record", ["/x", "--out", str(tmp / "r"), "--polling-interval", "0"], "--polling-interval"),
             ("bag_reindex", [str(tmp / "no_bag")], "not a bag folder"),
             ("sim_benchmark", ["--seconds", "-1"], "--seconds"),
             ("sim_benchmark", ["--trials", "0"], "--trials"),
             ("export_models", ["--out", str(tmp / "a_file")], "not a folder"),
             ("ik_bench", ["--rate", "0"], "--rate"),
             ("ik_bench", [str(tmp / "no_bag")], "no_bag"),
             ("hri_body_stream", [str(tmp / "none.npz")], "none.npz"),
             ("hri_body_stream", [str(tmp / "no_bag")], "no_bag"),
             ("hri_body_stream", [BAG, "--partner-distance", "0"], "--partner-distance"),
             ("hri_body_stream", [BAG, "--loops", "0"], "--loops"),
             ("hri_body_stream", [BAG, "--missing-link", "l_hand"], "--missing-link"),
             ("hri_body_stream", [BAG], "no Skeleton3D partner stream")]
    return sets


def test_every_cli_answers_bad_arguments_with_one_line(tmp_path, capfd):
    mains = _mains()
    for tool, argv, words in _bad_sets(tmp_path):
        t0 = time.monotonic()
        rc, out, err = _run(mains[tool], argv)
        cap = capfd.readouterr()          # C-level output (rcl logging) too
        text = (err + cap.err).strip()
        assert rc in (1, 2), (tool, argv, rc, out, text)
        assert "Traceback" not in text + out + cap.out, (tool, argv, text)
        lines = [ln for ln in text.splitlines() if ln.strip()]
        assert len(lines) == 1, (tool, argv, text)
        assert words in lines[0] and lines[0].startswith(f"{tool}: error: "), (tool, argv, lines[0])
        assert "[train] read" not in out, (tool, argv)          # nothing long started
        assert time.monotonic() - t0 < 10, (tool, argv)
    assert not (tmp_path / "m.npz").exists()


def test_installed_executables_give_one_line_and_exit_2(tmp_path, installed_env):
    for exe, argv in (("train", [BAG, "--out", str(tmp_path), "--rate", "0"]),
                      ("bvh_to_bag", ["a.bvh", "b.bvh", "--behavior", "x", "--out", str(tmp_path / "o")]),
                      ("bag_replay", [BAG, "--rate", "nan"])):
        res = subprocess.run([executable("interaction_learning", exe), *argv], capture_output=True, text=True, timeout=60,
                             env=installed_env)
        assert res.returncode == 2, (exe, res.stderr)
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


# -- BVH files that used to crash bvh_to_bag -----------------------------------------------------
def _bvh(frame_time="0.0333333", depth=2, frames=3):
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"]
    for k in range(depth - 1):
        lines += [f"JOINT J{k}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Yrotation Xrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    n_ch = 6 + 3 * (depth - 1)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    lines += [" ".join(["0.1"] * n_ch) for _ in range(frames)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("frame_time,words", [("inf", "Frame Time"), ("1e-300", "Frame Time"),
                                              ("nan", "Frame Time"), ("-1", "Frame Time"),
                                              ("0", "Frame Time")])
def test_bvh_to_bag_refuses_absurd_frame_times(tmp_path, frame_time, words):
    from interaction_learning.cli.bvh_to_bag import main
    a = tmp_path / "a.bvh"
    a.write_text(_bvh(frame_time))
    rc, out, err = _run(main, [str(a), str(a), "--behavior", "x", "--out", str(tmp_path / "bag")])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and words in err and "a.bvh:" in err, err
    assert not (tmp_path / "bag").exists()


def test_a_3000_deep_hierarchy_parses_and_writes_without_recursion(tmp_path):
    from interaction_learning.bvh import parse_bvh, read_bvh, write_bvh
    from interaction_learning.cli.bvh_to_bag import main
    text = _bvh(depth=3000, frames=2)
    bvh = parse_bvh(text, "deep.bvh")
    assert len(bvh.joints) == 3000 and bvh.joints[-1].parent == 2998
    assert bvh.motion.shape == (2, 6 + 3 * 2999)
    write_bvh(tmp_path / "deep.bvh", bvh)
    again = read_bvh(tmp_path / "deep.bvh")
    assert again.names == bvh.names and np.allclose(again.motion, bvh.motion)
    # bvh_to_bag: a clear error (these are no human joints), not a RecursionError.
    rc, out, err = _run(main, [str(tmp_path / "deep.bvh"), str(tmp_path / "deep.bvh"), "--behavior", "x",
                               "--out", str(tmp_path / "bag")])
    assert rc == 2 and "Recursion" not in err and len(err.strip().splitlines()) == 1, err


def test_bvh_writer_and_reader_agree_on_branching_hierarchies(tmp_path):
    """The iterative writer keeps the order of a branching hierarchy (children, End Sites)."""
    from interaction_learning.bvh import parse_bvh, read_bvh, write_bvh
    text = """HIERARCHY
ROOT Hips
{
OFFSET 0 0 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
JOINT L
{
OFFSET 1 0 0
CHANNELS 3 Zrotation Yrotation Xrotation
End Site
{
OFFSET 1 0 0
}
}
JOINT R
{
OFFSET -1 0 0
CHANNELS 3 Zrotation Yrotation Xrotation
JOINT R2
{
OFFSET -1 0 0
CHANNELS 3 Zrotation Yrotation Xrotation
End Site
{
OFFSET -1 0 0
}
}
}
}
MOTION
Frames: 2
Frame Time: 0.01
1 2 3 4 5 6 7 8 9 10 11 12 13 14 15
2 3 4 5 6 7 8 9 10 11 12 13 14 15 16
"""
    bvh = parse_bvh(text)
    assert [j.parent for j in bvh.joints] == [-1, 0, 0, 2]
    write_bvh(tmp_path / "b.bvh", bvh)
    again = read_bvh(tmp_path / "b.bvh")
    assert again.names == bvh.names and [j.parent for j in again.joints] == [-1, 0, 0, 2]
    np.testing.assert_allclose(again.motion, bvh.motion)
    p1, _ = bvh.forward_kinematics()
    p2, _ = again.forward_kinematics()
    np.testing.assert_allclose(p1, p2)


def test_renamed_contact_flags_keep_their_former_name_with_a_warning(tmp_path):
    """train's --contact-threshold and evaluate's --reach-radius were both --contact-radius:
    the former name still parses into the same value and says which name to use now."""
    from interaction_learning.cli import evaluate, train
    rc, _, err = _run(train.main, [BAG, "--out", str(tmp_path / "m.npz"), "--contact-radius", "0.2"])
    assert rc == 2 and "--contact-radius is deprecated, use --contact-threshold" in err, err
    assert "give --contact-adapt too" in err
    for argv in ([BAG, "--contact-radius", "0.2"], [BAG, "--reach-radius", "0.2"]):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            args = evaluate.build_parser().parse_args(argv)
        assert args.reach_radius_m == 0.2
        assert ("--contact-radius is deprecated, use --reach-radius" in err.getvalue()) == \
            (argv[1] == "--contact-radius"), err.getvalue()

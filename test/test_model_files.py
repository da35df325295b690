"""Model files validated fully before use (issue 13, defect 2): a generator of broken model
files; every one is refused with one ModelFileError naming the file; ~/load_model answers every
request and keeps the running model; start-up with a bad file is one line, no traceback."""
import io
import json
import subprocess
import time
import zipfile

import numpy as np
import pytest
from rclpy.parameter import Parameter

from conftest import driver_and_executor, sample_model_files, spin_until
from interaction_learning import skeleton as sk
from interaction_learning.model_io import ModelFileError, load_library, save_library


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return sample_model_files(tmp_path_factory.mktemp("good_models"), ("punch_right_high", "kick_left_low"), 1,
                              pm_im=dict(n_states=4, n_iter=3), ppca_im=dict(tau=3, n_components=3))


def _parts(path):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays.pop("meta")).decode())
    return meta, arrays


def _write(path, meta, arrays, raw_meta=None):
    blob = raw_meta if raw_meta is not None else json.dumps(meta).encode()
    np.savez_compressed(path, meta=np.frombuffer(blob, dtype=np.uint8), **arrays)
    return path


def _edit(**changes):
    def f(meta, arrays):
        for k, v in changes.items():
            meta[k] = v
    return f


def _set(key, fn):
    def f(meta, arrays):
        arrays[key] = fn(arrays[key].copy())
    return f


def _meta_path(path_keys, value):
    def f(meta, arrays):
        d = meta
        for k in path_keys[:-1]:
            d = d[k]
        d[path_keys[-1]] = value
    return f


def _not_pd(c):
    c[0, 0] = -c[0, 0] - 1.0
    return c


# (name, algorithm, mutation, words the message must contain)
CASES = [
    ("params_int", "pm_im", _edit(params=7), "params"),
    ("behaviors_int", "pm_im", _edit(behaviors=3), "behaviors"),
    ("joint_names_int", "pm_im", _edit(joint_names_a=54), "joint_names_a"),
    ("joint_names_b_numbers", "ppca_im", _edit(joint_names_b=list(range(54))), "joint_names_b"),
    ("huge_window", "pm_im", _meta_path(["selection", "window"], 10 ** 12), "window"),
    ("window_float", "pm_im", _meta_path(["selection", "window"], 2.5), "window"),
    ("negative_hysteresis", "pm_im", _meta_path(["selection", "hysteresis"], -1), "hysteresis"),
    ("bad_response", "pm_im", _meta_path(["params", "response"], "bogus"), "response"),
    ("response_int", "pm_im", _meta_path(["params", "response"], 3), "response"),
    ("unknown_param", "pm_im", _meta_path(["params", "frobnicate"], 1), "frobnicate"),
    ("param_dict", "pm_im", _meta_path(["params", "n_iter"], {"a": 1}), "n_iter"),
    ("negative_transitions", "pm_im", _set("pm_im/b0/transmat", lambda t: t - 2 * t.max()), "transmat"),
    ("rows_not_summing", "pm_im", _set("pm_im/b1/transmat", lambda t: t * 2), "transmat"),
    ("zero_startprob", "pm_im", _set("pm_im/b0/startprob", lambda p: p * 0), "startprob"),
    ("nan_means", "pm_im", _set("pm_im/b0/means_a", lambda m: m * np.nan), "means_a"),
    ("not_pd_covariance", "pm_im", _set("pm_im/b1/covars_b", lambda c: np.stack([_not_pd(x) for x in c])),
     "positive definite"),
    ("wrong_shape", "pm_im", _set("pm_im/b0/means_b", lambda m: m[:, :10]), "means_b"),
    ("int_array", "pm_im", _set("pm_im/b0/startprob", lambda p: np.ones(p.shape, dtype=np.int64)), "startprob"),
    ("missing_array", "pm_im", lambda meta, arrays: arrays.pop("pm_im/b1/covars_a"), "covars_a"),
    ("extra_array", "pm_im", lambda meta, arrays: arrays.update({"pm_im/b0/evil": np.zeros(3)}), "evil"),
    ("extra_behavior_index", "pm_im", lambda meta, arrays: arrays.update({"pm_im/b9/transmat": np.eye(2)}), "b9"),
    ("other_algorithm_array", "pm_im", lambda meta, arrays: arrays.update({"ppca_im/b0/mean": np.zeros(2)}),
     "ppca_im/b0/mean"),
    ("top_level_array", "pm_im", lambda meta, arrays: arrays.update({"evil": np.zeros(3)}), "evil"),
    ("object_array", "pm_im", None, "dtype"),
    ("string_array", "pm_im", lambda meta, arrays: arrays.update({"pm_im/b0/transmat": np.array(["a", "b"])}),
     "dtype"),
    ("noise_variance_negative", "ppca_im", _meta_path(["model", "per_behavior", 0, "noise_variance"], -1.0),
     "noise_variance"),
    ("noise_variance_string", "ppca_im", _meta_path(["model", "per_behavior", 0, "noise_variance"], "x"),
     "noise_variance"),
    ("per_behavior_int", "ppca_im", _meta_path(["model", "per_behavior"], 5), "per_behavior"),
    ("per_behavior_entry_int", "ppca_im", _meta_path(["model", "per_behavior", 1], 5), "per_behavior"),
    ("model_list", "ppca_im", _edit(model=[1, 2]), "model"),
    ("zero_scale", "ppca_im", _set("ppca_im/b0/scale", lambda s: s * 0), "scale"),
    ("components_shape", "ppca_im", _set("ppca_im/b1/components", lambda c: c[:, :-1]), "components"),
    ("tau_mismatch", "ppca_im", _meta_path(["params", "tau"], 50), "components"),
    ("tau_huge", "ppca_im", _meta_path(["params", "tau"], 10 ** 15), "components"),
    ("sample_rate_zero", "pm_im", _edit(sample_rate=0), "sample_rate"),
    ("sample_rate_string", "pm_im", _edit(sample_rate="10"), "sample_rate"),
    ("sample_rate_huge", "pm_im", _edit(sample_rate=1e9), "sample_rate"),
    ("unknown_algorithm", "pm_im", _edit(algorithm="evil_im"), "evil_im"),
    ("algorithm_list", "pm_im", _edit(algorithm=["pm_im"]), "algorithm"),
    ("features_list", "pm_im", _edit(features=["angles"]), "features"),
    ("unknown_features", "pm_im", _edit(features="voxels"), "voxels"),
    ("format_version", "pm_im", _edit(format_version=99), "version"),
    ("format_name", "pm_im", _edit(format="something.else"), "format"),
    ("duplicate_behaviors", "pm_im", _edit(behaviors=["a", "a"]), "duplicate"),
    ("empty_behaviors", "pm_im", _edit(behaviors=[]), "behaviors"),
    ("behaviors_mismatch", "pm_im", _edit(behaviors=["x", "y", "z"]), "behaviour"),
    ("missing_selection", "pm_im", lambda meta, arrays: meta.pop("selection"), "selection"),
    ("meta_not_object", "pm_im", "raw:[1, 2, 3]", "not an object"),
    ("meta_not_json", "pm_im", "raw:{nope", "JSON"),
    ("meta_not_utf8", "pm_im", b"raw:\xff\xfe", "JSON"),
]


def _make(path, good_path, mutate):
    meta, arrays = _parts(good_path)
    if isinstance(mutate, (str, bytes)):
        raw = mutate[4:] if isinstance(mutate, bytes) else mutate[4:].encode()
        return _write(path, meta, arrays, raw_meta=raw)
    mutate(meta, arrays)
    return _write(path, meta, arrays)


def broken_model_files(folder, good):
    """Every broken file of the generator: [(path, words)]."""
    out = []
    for name, algo, mutate, words in CASES:
        path = folder / f"{name}.npz"
        if name == "object_array":
            meta, arrays = _parts(good[algo])
            # An object array (pickled): np.savez stores it with allow_pickle.
            arrays["pm_im/b0/transmat"] = np.array([{"x": 1}], dtype=object)
            _write(path, meta, arrays)
        else:
            _make(path, good[algo], mutate)
        out.append((path, words))
    # Files that are not model files at all.
    for name, data in (("empty", b""), ("not_a_zip", b"hello, world"), ("zip_header_only", b"PK\x03\x04" + b"\0" * 30)):
        (folder / f"{name}.npz").write_bytes(data)
        out.append((folder / f"{name}.npz", "not a readable model file"))
    trunc = folder / "truncated.npz"
    blob = good["pm_im"].read_bytes()
    trunc.write_bytes(blob[: len(blob) // 2])
    out.append((trunc, "not a readable model file"))
    # An array whose header declares 4 GiB in a member holding a few bytes.
    liar = folder / "declares_4GiB.npz"
    meta, arrays = _parts(good["pm_im"])
    _write(liar, meta, arrays)
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (2 ** 29,)})
    with zipfile.ZipFile(liar, "a") as z:
        z.writestr("pm_im/b0/extra.npy", hdr.getvalue() + b"\0" * 64)
    out.append((liar, "declares"))
    return out


def test_every_broken_model_file_is_refused_with_one_clear_error(tmp_path, good):
    for path, words in broken_model_files(tmp_path, good):
        with pytest.raises(ModelFileError) as exc:
            load_library(path)
        msg = str(exc.value)
        assert str(path) in msg and words.lower() in msg.lower(), (path.name, msg)
        assert "\n" not in msg, (path.name, msg)
    for algo in good:                           # the generator's base files are fine
        load_library(good[algo])


def test_an_oversized_array_is_refused_before_decompression(tmp_path, good):
    """A valid model plus a large array under an extra key: refused from the zip directory,
    without decompressing it (here with a 4 MB limit and a 64 MB array)."""
    meta, arrays = _parts(good["pm_im"])
    arrays["pm_im/b0/padding"] = np.zeros(8 << 20)          # 64 MB, compresses to ~60 kB
    path = _write(tmp_path / "big.npz", meta, arrays)
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match="refused before decompression"):
        load_library(path, max_bytes=4 << 20)
    assert time.perf_counter() - t0 < 0.5                    # the 64 MB are never inflated
    with pytest.raises(ModelFileError, match="not part of the format"):
        load_library(path)                                   # within the size limit: unknown key


def test_load_model_service_answers_every_broken_file_and_keeps_the_model(ros_context, good, tmp_path):
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_msgs.msg import AgentPosture, InteractionResponse
    from interaction_msgs.srv import LoadModel
    node = InteractionInferenceNode(context=ros_context,
                                    parameter_overrides=[Parameter("model", value=str(good["pm_im"]))])
    with driver_and_executor(ros_context, node, name="loader") as (test, ex):
        got = []
        test.create_subscription(InteractionResponse, "/interaction/response", got.append, 100)
        pub = test.create_publisher(AgentPosture, "/interaction/observed", 10)
        cli = test.create_client(LoadModel, "/interaction_inference/load_model")
        assert spin_until(ex, cli.service_is_ready, 10.0)
        engine = node.engine
        files = broken_model_files(tmp_path, good)
        for path, _ in files:
            fut = cli.call_async(LoadModel.Request(path=str(path)))
            assert spin_until(ex, fut.done, 10.0), f"no answer for {path.name}"
            res = fut.result()
            assert res.success is False and "kept the running model" in res.message, (path.name, res.message)
            assert str(path) in res.message
            assert node.engine is engine
        # The old model still answers.
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        m = AgentPosture(agent_id="h", role=AgentPosture.ROLE_OPPONENT, tracking_state=AgentPosture.TRACKING_TRACKED,
                         joint_names=list(sk.ANGLE_NAMES), angles=[0.1] * 54)
        pub.publish(m)
        assert spin_until(ex, lambda: len(got) == 1, 5.0)
        assert np.all(np.isfinite(got[0].positions))


def test_start_up_with_a_bad_model_file_is_one_line(good, tmp_path, installed_env):
    from interaction_bringup.processes import executable
    files = dict((p.name, p) for p, _ in broken_model_files(tmp_path, good))
    for name in ("params_int.npz", "huge_window.npz", "declares_4GiB.npz", "per_behavior_entry_int.npz"):
        res = subprocess.run([executable("interaction_learning", "interaction_inference"), "--ros-args",
                              "-p", f"model:={files[name]}"], capture_output=True, text=True, timeout=60,
                             env=installed_env)
        text = (res.stdout + res.stderr).strip()
        assert res.returncode == 1, (name, text)
        assert "Traceback" not in text and len(text.splitlines()) == 1, (name, text)
        assert name in text


def test_every_registered_algorithm_round_trips_through_the_validated_reader(tmp_path):
    """The strict reader accepts what every algorithm writes (its own array layout, e.g. not
    per-behaviour) and refuses an array it does not read."""
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.models import algorithm_names
    from interaction_learning.synthetic import demos
    data = demos(2, n_trials=3, seed=0, T=40, da=4, db=4)
    small = {"pm_im": dict(n_states=3, n_iter=2), "ppca_im": dict(tau=2, n_components=2),
             "hmm_ppca_im": dict(n_states=3, n_iter=2)}
    names_a, names_b = [f"a{i}" for i in range(4)], [f"b{i}" for i in range(4)]
    for algo in algorithm_names():
        lib = InteractionLibrary(algo, random_state=0, **small.get(algo, {})).fit(data)
        path = tmp_path / f"{algo}.npz"
        save_library(path, lib, names_a, names_b, 10.0)
        again, meta = load_library(path)
        assert again.behaviors_ == lib.behaviors_ and meta["algorithm"] == algo
        meta, arrays = _parts(path)
        arrays[f"{algo}/unexpected"] = np.zeros(2)
        with pytest.raises(ModelFileError, match="not part of the format"):
            load_library(_write(tmp_path / f"{algo}_extra.npz", meta, arrays))

"""Node performance structure: one thread per node process, model loading off the executor
thread (frames keep flowing while a file is read, then an atomic swap)."""
import threading
import time

from rclpy.parameter import Parameter

from interaction_msgs.srv import LoadModel
from ros_helpers import bag_messages
from test_pipeline_nodes import BEHAVIORS, HELD_OUT, Graph, models  # noqa: F401  (fixture)


def test_frames_keep_flowing_while_a_model_loads(ros_context, models):  # noqa: F811
    g = Graph(ros_context, models["pm_im"])
    try:
        node = g.inference
        real = node._load_engine
        loading = {"threads": set()}
        release = threading.Event()

        def slow_load(path):
            loading["threads"].add(threading.current_thread().name)
            release.wait(5.0)                   # a slow disk: held until the test lets go
            return real(path)
        node._load_engine = slow_load
        client = g.node.create_client(LoadModel, "/interaction_inference/load_model")
        assert g.settle(client.service_is_ready)
        fut = client.call_async(LoadModel.Request(path=str(models["ppca_im"])))
        msgs = [m for _, m in bag_messages(HELD_OUT)]
        assert g.settle(lambda: bool(loading["threads"]), 3.0)
        n = len(g.responses)
        g.feed(msgs[:30])
        # The old model answered every frame while the new one was still loading.
        ok = g.settle(lambda: len(g.responses) >= n + 10, 3.0)
        assert ok, (n, len(g.responses), node.frames, g.ingest.received, len(g.observed))
        assert not fut.done() and all(r.algorithm == "pm_im" for r in g.responses)
        assert loading["threads"] == {"load_model"}          # not the executor thread
        release.set()
        assert g.settle(fut.done, 5.0)
        assert fut.result().success and list(fut.result().behaviors) == BEHAVIORS
        g.feed(msgs[30:])
        assert g.settle(lambda: g.responses[-1].algorithm == "ppca_im")
    finally:
        g.close()

"""Bringing the interaction graph up: it depends on every other package of the workspace and
none depends on it.

* ``launch/pipeline.launch.py`` with ``config/pipeline.yaml`` (the nodes' parameters) and
  ``config/fastdds_discovery.xml`` (the discovery profile the launch and ``scripts/env.sh`` use);
* :mod:`~interaction_bringup.composed` — the executables ``composed_inference`` and
  ``composed_nao`` (the nodes composed in one process);
* :mod:`~interaction_bringup.processes` — the one launcher of node processes (main job, studies,
  tests); :mod:`~interaction_bringup.process_graph` — the node graph as processes, a recorder and
  bag replays.
"""

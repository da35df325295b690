"""Joint names given at import: a recording's joints renamed to the names the project knows.

The position features find a person's parts by the usual names (``right_shoulder``,
``LeftHand``, ``SHOULDER_LEFT``, ``pelvis``, ... :func:`interaction_learning.features.side_joint`);
a recording whose tracker calls them otherwise (``RSho``, ``joint_7``) is renamed on the way in,
from a mapping file (``import_skeletons --joint-map FILE``) and/or ``--rename SRC=DST``:

    # joints.yaml (YAML or JSON, read with safe loading): source name: name in the bags
    RSho: right_shoulder
    LSho: left_shoulder
    RWri: right_hand

The mapping applies to both people. A source name in none of the recordings, a source named
twice, or two joints of one person ending with the same name is an error naming the file and
line (or the ``--rename`` argument). No rclpy.
"""
from __future__ import annotations

from . import RecordingError

__all__ = ["JointMapError", "read_joint_map", "parse_renames", "apply_joint_map"]


class JointMapError(RecordingError):
    """A bad joint mapping; the message names the file and line (or the --rename argument)."""


def read_joint_map(path) -> list:
    """[(source name, new name, where)] of a mapping file, ``where`` = "FILE:LINE"."""
    import ruamel.yaml
    from ruamel.yaml.nodes import MappingNode, ScalarNode
    path = str(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise JointMapError(f"{path}: cannot read the joint map ({exc})") from None
    try:
        # composed, not constructed: nothing is executed, and the nodes keep their line numbers
        root = ruamel.yaml.YAML(typ="safe", pure=True).compose(text)
    except ruamel.yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise JointMapError(f"{path}{line}: not a YAML/JSON joint map ({problem})") from None
    if root is None:
        raise JointMapError(f"{path}: the joint map is empty")
    if not isinstance(root, MappingNode):
        raise JointMapError(f"{path}:{root.start_mark.line + 1}: a joint map is a mapping "
                            f"'SOURCE: NEW_NAME', one per line")
    out = []
    for key, value in root.value:
        where = f"{path}:{key.start_mark.line + 1}"
        if not (isinstance(key, ScalarNode) and isinstance(value, ScalarNode)
                and key.value.strip() and value.value.strip()):
            raise JointMapError(f"{where}: expected 'SOURCE: NEW_NAME' (two non-empty names)")
        out.append((key.value.strip(), value.value.strip(), where))
    return out


def parse_renames(items) -> list:
    """``--rename SRC=DST`` words -> [(source, new name, where)]."""
    out = []
    for k, item in enumerate(items, 1):
        src, sep, dst = str(item).partition("=")
        where = f"--rename {item!r} (argument {k})"
        if not sep or not src.strip() or not dst.strip() or "=" in dst:
            raise JointMapError(f"{where}: expected SRC=DST, e.g. RSho=right_shoulder")
        out.append((src.strip(), dst.strip(), where))
    return out


def apply_joint_map(trials, entries) -> dict:
    """Rename both people's joints of every trial (in place) by ``entries`` [(source, new,
    where)]; returns the mapping {source: new}, also recorded in each trial's ``source``
    (the bags' info). Checks first, changes nothing on an error."""
    first = {}
    for src, dst, where in entries:
        if src in first:
            raise JointMapError(f"{where}: joint {src!r} is renamed twice (first at {first[src][1]})")
        first[src] = (dst, where)
    known = sorted({j for t in trials for j in (*t.partner_joints, *t.controlled_joints)})
    for src, (dst, where) in first.items():
        if src not in known:
            raise JointMapError(f"{where}: joint {src!r} is in none of the recordings; their "
                                f"joints: {', '.join(known)}")
    mapping = {src: dst for src, (dst, _) in first.items()}
    renamed = []
    for t in trials:
        for who in ("partner", "controlled"):
            old = getattr(t, f"{who}_joints")
            new = tuple(mapping.get(j, j) for j in old)
            seen = {}
            for j_old, j_new in zip(old, new):
                if j_new in seen:
                    src = j_old if j_old in first else seen[j_new]
                    raise JointMapError(
                        f"{first[src][1]}: {src!r} -> {j_new!r} gives the {who} two joints named "
                        f"{j_new!r} ({seen[j_new]!r} and {j_old!r}) in "
                        f"{t.source.get('file', t.group)}")
                seen[j_new] = j_old
            renamed.append((t, who, new))
    for t, who, new in renamed:
        setattr(t, f"{who}_joints", new)
    for t in trials:
        t.source = dict(t.source, joint_map=mapping)
    return mapping

"""Message definitions for bag schemas, ROS-free.

rosbags' Jazzy typestore knows the standard interfaces; any other type
(ours, lpg_msgs, or a package someone adds) is read from the ``.msg`` files
that colcon installs under ``<prefix>/share/<package>/msg/`` of every prefix
on ``AMENT_PREFIX_PATH`` (and of the venv).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_NAME_NODE = 2  # rosbags Nodetype.NAME: a field whose type is another message


def share_dirs() -> list[Path]:
    """``share/`` folders to look for interface files in, first wins."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


def find_msg_file(type_name: str) -> Path | None:
    """The ``.msg`` file of ``pkg/msg/Name``, or None."""
    package, kind, name = type_name.split("/")
    for share in share_dirs():
        path = share / package / kind / f"{name}.msg"
        if path.is_file():
            return path
    return None


def _referenced(desc) -> list[str]:
    node, value = desc
    if node == _NAME_NODE:
        return [value]
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        return _referenced(value[0])
    return []


def ensure_type(typestore: Typestore, type_name: str) -> None:
    """Register ``type_name`` and every type it uses into ``typestore``.

    Raises:
        KeyError: A type that neither the store nor any ``.msg`` file knows.
    """
    pending = [type_name]
    while pending:
        name = pending.pop()
        if name in typestore.fielddefs:
            continue
        path = find_msg_file(name)
        if path is None:
            raise KeyError(f"no definition of {name} (searched {', '.join(map(str, share_dirs()))})")
        types = get_types_from_msg(path.read_text(), name)
        typestore.register(types)
        for _, fields in types.values():
            for _, desc in fields:
                pending.extend(t for t in _referenced(desc) if t not in typestore.fielddefs)


def jazzy_typestore() -> Typestore:
    """A fresh Jazzy typestore (types get added to it as topics appear)."""
    return get_typestore(Stores.ROS2_JAZZY)

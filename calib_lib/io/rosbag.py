"""ROS bags (ROS 1 ``.bag`` files, ROS 2 bag folders) of sensor_msgs/msg/JointState.

Messages are stamped by header.stamp (s). Joints are matched by name to the
robot's chain order: exact names, or names with one common prefix (``ur5_``).
The UR driver publishes names in alphabetical order; the writer does the same.
Positions are rad. Uses the ``rosbags`` library, ROS 1 Noetic and ROS 2
Humble message definitions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags import rosbag1, rosbag2
from rosbags.typesys import Stores, get_typestore

from calib_lib.errors import DatasetError
from calib_lib.files import atomic_target
from calib_lib.io.records import JointStream
from calib_lib.io.validate import joint_stream, writer_arrays
from calib_lib.reading import load_yaml, regular_file

JOINT_STATE = "sensor_msgs/msg/JointState"
STORES = {1: Stores.ROS1_NOETIC, 2: Stores.ROS2_HUMBLE}


def write_bag(path: Path, t, q, joint_names, topic: str, version: int) -> Path:
    """Write t (N,) s and q (N, n) rad as JointState messages, names in alphabetical order."""
    names = [str(name) for name in joint_names]
    t, q = writer_arrays(path, t, q, len(names), "q")
    if np.any(t < 0):
        raise DatasetError(path, "ROS time stamps cannot be negative")
    stamps = np.round(t * 1e9).astype(np.int64)
    order = sorted(range(len(names)), key=names.__getitem__)
    store = get_typestore(STORES[version])
    types = store.types
    serialize = store.serialize_ros1 if version == 1 else store.serialize_cdr
    with atomic_target(path) as tmp:
        writer = rosbag1.Writer(tmp) if version == 1 else rosbag2.Writer(tmp, version=9)
        with writer:
            connection = writer.add_connection(topic, JOINT_STATE, typestore=store)
            for k, stamp in enumerate(stamps.tolist()):
                time = types["builtin_interfaces/msg/Time"](stamp // 10**9, stamp % 10**9)
                header_fields = {"seq": k} if version == 1 else {}
                header = types["std_msgs/msg/Header"](**header_fields, stamp=time, frame_id="")
                msg = types[JOINT_STATE](
                    header=header,
                    name=[names[i] for i in order],
                    position=q[k, order],
                    velocity=np.empty(0),
                    effort=np.empty(0),
                )
                writer.write(connection, stamp, serialize(msg, JOINT_STATE))
    return Path(path)


def read_bag(path: Path, joint_names, topic: str, version: int) -> JointStream:
    """Joints (s, rad) in chain order ``joint_names`` from a bag's JointState topic."""
    path = Path(path)
    if version == 1:
        if not path.exists():
            raise DatasetError(path, "bag file not found")
        regular_file(path, "ROS 1 bag file")
    else:
        _check_bag_folder(path)
    try:
        stamps, names, positions = _messages(path, topic, version)
    except DatasetError:
        raise
    except Exception as err:
        # A cut or damaged bag makes rosbags and its storage back ends raise many
        # types (ReaderError, SerdeError, apsw.CorruptError, AssertionError,
        # UnicodeDecodeError, KeyError, ...): report them all as one input error.
        raise DatasetError(
            path, f"cannot read the bag; truncated or corrupt? ({type(err).__name__}: {err})"
        ) from None
    if not stamps:
        raise DatasetError(path, f"no messages on topic {topic!r}")
    chain = [str(name) for name in joint_names]
    q, matches = np.empty((len(stamps), len(chain))), {}
    for k, (msg_names, position) in enumerate(zip(names, positions, strict=True)):
        if len(position) != len(msg_names):
            raise DatasetError(
                path, f"message {k + 1}: {len(msg_names)} joint names but {len(position)} positions"
            )
        if msg_names not in matches:
            matches[msg_names] = match_names(path, msg_names, tuple(chain), k)
        q[k] = position[matches[msg_names][0]]
    notes = [
        f"joint names carry the prefix {p!r}" for p in sorted({m[1] for m in matches.values()}) if p
    ]
    if not np.all(np.isfinite(q)):
        k, j = np.argwhere(~np.isfinite(q))[0]
        raise DatasetError(path, f"message {k + 1}, joint {chain[j]!r}: NaN or inf")
    return joint_stream(
        path,
        np.array(stamps),
        q,
        "rad",
        lambda k, j: f"message {k + 1}, joint {chain[j]!r}",
        lambda k: f"message {k + 1}",
        notes,
    )


def _check_bag_folder(path: Path) -> None:
    """DatasetError unless path is a ROS 2 bag folder whose metadata.yaml reads safely and
    whose files are all regular files (a FIFO would block the storage back end)."""
    if not (path / "metadata.yaml").exists():
        raise DatasetError(path, "not a ROS 2 bag: expected a folder with metadata.yaml")
    load_yaml(path / "metadata.yaml", "ROS 2 bag metadata file")
    for entry in sorted(path.iterdir()):
        if not entry.is_dir():
            regular_file(entry, "file of a ROS 2 bag")


def _messages(path: Path, topic: str, version: int):
    """(stamps in s, name lists, position arrays) of the topic's messages, in bag order."""
    store = get_typestore(STORES[version])
    deserialize = store.deserialize_ros1 if version == 1 else store.deserialize_cdr
    stamps, names, positions = [], [], []
    with rosbag1.Reader(path) if version == 1 else rosbag2.Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = sorted({c.topic for c in reader.connections})
            raise DatasetError(path, f"no topic {topic!r}; the bag has {topics}")
        for connection in connections:
            if connection.msgtype != JOINT_STATE:
                raise DatasetError(
                    path, f"topic {topic!r} holds {connection.msgtype}, not {JOINT_STATE}"
                )
        for connection, _, raw in reader.messages(connections=connections):
            msg = deserialize(raw, connection.msgtype)
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            names.append(tuple(msg.name))
            positions.append(np.asarray(msg.position, dtype=float))
    return stamps, names, positions


def match_names(path: Path, bag_names: tuple[str, ...], chain: tuple[str, ...], k: int):
    """Indices of the chain's joints in a message's names, and the names' common prefix."""
    index, prefixes = [], set()
    for name in chain:
        hits = [i for i, b in enumerate(bag_names) if b == name]
        hits = hits or [i for i, b in enumerate(bag_names) if b.endswith(name)]
        if len(hits) != 1:
            problem = "is not among" if not hits else "matches several of"
            raise DatasetError(
                path,
                f"message {k + 1}: joint {name!r} {problem} the bag's "
                f"{len(bag_names)} names {list(bag_names)}; the robot's joints "
                f"are {list(chain)}",
            )
        index.append(hits[0])
        prefixes.add(bag_names[hits[0]][: len(bag_names[hits[0]]) - len(name)])
    if len(prefixes) > 1:
        raise DatasetError(
            path, f"message {k + 1}: joint names carry different prefixes {sorted(prefixes)}"
        )
    return np.array(index), prefixes.pop()

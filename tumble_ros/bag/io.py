"""rosbag2 bags with the ``rosbags`` library: open with validation, write, shift header stamps.

Reading goes through rosbags' :class:`~rosbags.rosbag2.Reader`, which understands the rosbag2
layouts ``ros2 bag`` has written (metadata versions up to 9, ``sqlite3`` and ``mcap`` storage).
:func:`open_bag` adds what a command-line tool needs before it acts on a bag: every failure
(missing ``metadata.yaml``, a truncated storage file, metadata that disagrees with its storage,
unreadable records) becomes one :class:`BagError` whose message is a single line naming the
bag, instead of whichever exception the reader happens to raise.

Types come from rosbags' ROS 2 Jazzy type store; a type the store lacks is registered from the
definition the bag carries (``mcap`` schemas, ``sqlite3`` message_definitions), when it carries
one. :attr:`TopicInfo.known` says whether messages of a topic can be decoded.

No ROS imports: replay and record (which use rclpy) build on this.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import Any

import yaml
from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from tumble_ros.bag.qos import RELIABLE_KEEP_LAST_10

#: Storage plugins by the names ``ros2 bag`` uses (``--storage``).
STORAGE_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
DEFAULT_STORAGE = "mcap"

#: Metadata versions rosbags' writer produces (8: Iron, 9: Jazzy). Reading covers versions 1-9.
WRITABLE_METADATA_VERSIONS = (8, 9)
DEFAULT_METADATA_VERSION = 9

HEADER_TYPE = "std_msgs/msg/Header"
NANOSECONDS_PER_SECOND = 1_000_000_000

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_SQLITE_HEADER_SIZE = 100
_STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}

#: Where the bundled demo flight lives inside the package.
DEMO_FLIGHT_RESOURCE = "data/flights/demo_ascent"


class BagError(Exception):
    """A bag that cannot be read or written as asked; the message is one line naming it."""


def new_typestore() -> Typestore:
    """A fresh ROS 2 Jazzy type store (one per bag: registering a bag's types changes it)."""
    return get_typestore(Stores.ROS2_JAZZY)


def demo_flight_path() -> Path:
    """The bundled demo ascent (a rosbag2 directory inside the installed package)."""
    return Path(str(resources.files("tumble_ros").joinpath(DEMO_FLIGHT_RESOURCE)))


def normalize_topic(name: str) -> str:
    """The fully qualified form of a topic name, as bags store them (``a/b`` -> ``/a/b``)."""
    name = name.strip()
    return name if name.startswith("/") else "/" + name


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes
    ----------
    name : str
        Fully qualified topic name.
    msgtype : str
        Message type, ``package/msg/Name``.
    message_count : int
        Messages recorded.
    offered_qos : tuple of rosbags.interfaces.Qos
        The QoS profiles its publishers offered (may be empty in old bags).
    known : bool
        Whether the type store can decode the type (Jazzy type, or defined in the bag).
    """

    name: str
    msgtype: str
    message_count: int
    offered_qos: tuple[Qos, ...]
    known: bool


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log time (ns since the epoch) and CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def _check_storage_file(path: Path) -> None:
    """Refuse a storage file that is visibly incomplete, before the reader trips over it."""
    try:
        size = path.stat().st_size
        with path.open("rb") as stream:
            head = stream.read(_SQLITE_HEADER_SIZE)
            if path.suffix == ".mcap":
                stream.seek(max(0, size - len(_MCAP_MAGIC)))
                tail = stream.read()
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None
    if path.suffix == ".mcap":
        if not head.startswith(_MCAP_MAGIC):
            raise BagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
        if size < 2 * len(_MCAP_MAGIC) or tail != _MCAP_MAGIC:
            raise BagError(f"{path}: truncated MCAP file (no end magic; {size} bytes)")
    elif path.suffix == ".db3":
        if len(head) < _SQLITE_HEADER_SIZE or not head.startswith(_SQLITE_MAGIC):
            raise BagError(f"{path}: not an SQLite database (or truncated to {size} bytes)")
        page_size = int.from_bytes(head[16:18], "big")
        page_size = 65536 if page_size == 1 else page_size
        if page_size < 512 or page_size & (page_size - 1):
            raise BagError(f"{path}: not an SQLite database (page size {page_size})")
        change_counter = head[24:28]
        page_count = int.from_bytes(head[28:32], "big")
        # The in-header page count is valid only when "version-valid-for" equals the counter.
        if head[92:96] == change_counter and page_count and size < page_count * page_size:
            raise BagError(
                f"{path}: truncated SQLite database ({size} bytes of {page_count * page_size})"
            )
        if size % page_size:
            raise BagError(f"{path}: truncated SQLite database ({size} bytes, not whole pages)")


def _storage_files(path: Path) -> tuple[list[Path], int | None, str]:
    """Storage files, metadata version and storage id of a bag directory or storage file."""
    if path.is_file():
        storage = _STORAGE_SUFFIXES.get(path.suffix)
        if storage is None:
            raise BagError(f"{path}: not a rosbag2 bag (a directory, or a .mcap or .db3 file)")
        return [path], None, storage
    metadata_path = path / "metadata.yaml"
    if not metadata_path.is_file():
        raise BagError(f"{path}: no metadata.yaml, not a rosbag2 bag directory")
    try:
        document = yaml.safe_load(metadata_path.read_text(encoding="utf-8"))
        info = document["rosbag2_bagfile_information"]
        version = int(info["version"])
        storage = str(info["storage_identifier"])
        files = [path / Path(str(name)).name for name in info["relative_file_paths"]]
    except OSError as exc:
        raise BagError(f"{metadata_path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise BagError(f"{metadata_path}: not YAML: {_one_line(exc)}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise BagError(f"{metadata_path}: not rosbag2 metadata ({_one_line(exc)})") from None
    if storage not in STORAGE_PLUGINS:
        raise BagError(f"{path}: storage {storage!r} is not supported (mcap or sqlite3)")
    missing = [file.name for file in files if not file.is_file()]
    if missing:
        raise BagError(f"{path}: storage file(s) missing: {', '.join(missing)}")
    if not files:
        raise BagError(f"{metadata_path}: lists no storage files")
    return files, version, storage


def _same_stream(a: Connection, b: Connection) -> bool:
    """rosbags' own criterion for a metadata connection matching a storage connection."""
    return (
        a.topic == b.topic
        and a.msgtype == b.msgtype
        and a.ext == b.ext
        and (not a.digest or not b.digest or a.digest == b.digest)
    )


def _check_metadata_matches_storage(path: Path, reader: Reader) -> None:
    """Refuse metadata whose topics the storage does not hold.

    The directory reader pairs each topic of metadata.yaml with the storage's by name, type, QoS
    and type hash; a topic with no partner would silently yield no messages.
    """
    storages = getattr(reader.storage, "storages", None)
    if not storages:
        return
    stored = [conn for storage in storages for conn in storage.connections]
    for conn in reader.connections:
        if conn.msgcount and not any(_same_stream(conn, other) for other in stored):
            raise BagError(
                f"{path}: metadata.yaml lists {conn.topic} ({conn.msgtype}) with "
                f"{conn.msgcount} message(s) that the storage does not hold with the same "
                "type and QoS"
            )


def _register_bag_types(typestore: Typestore, connections: Sequence[Connection]) -> None:
    """Teach the type store the types it lacks from the definitions the bag carries."""
    for conn in connections:
        if conn.msgtype in typestore.types or conn.msgdef.format == MessageDefinitionFormat.NONE:
            continue
        try:
            if conn.msgdef.format == MessageDefinitionFormat.MSG:
                types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
            else:
                types = get_types_from_idl(conn.msgdef.data)
            typestore.register(types)
        except Exception:  # noqa: BLE001 - a bad definition only leaves the type unknown
            continue


class Bag:
    """An open, validated rosbag2 bag; use :func:`open_bag`. A context manager.

    Attributes
    ----------
    path : pathlib.Path
        The bag directory (or storage file).
    storage : str
        ``mcap`` or ``sqlite3``.
    metadata_version : int or None
        rosbag2 metadata version (None for a bare storage file).
    typestore : rosbags Typestore
        Jazzy types plus the types defined in the bag.
    topics : dict of str to TopicInfo
        By fully qualified name, in the bag's order.
    start_ns, end_ns : int or None
        Log times of the first and last message, ns since the epoch (None if empty).
    message_count : int
    """

    def __init__(self, path: Path, reader: Reader, storage: str, version: int | None) -> None:
        self.path = path
        self.storage = storage
        self.metadata_version = version
        self._reader = reader
        self.typestore = new_typestore()
        _register_bag_types(self.typestore, reader.connections)
        self.topics: dict[str, TopicInfo] = {}
        for conn in reader.connections:
            ext = conn.ext
            qos = tuple(ext.offered_qos_profiles) if isinstance(ext, ConnectionExtRosbag2) else ()
            previous = self.topics.get(conn.topic)
            if previous is not None and previous.msgtype != conn.msgtype:
                raise BagError(
                    f"{path}: topic {conn.topic} is recorded with two types, "
                    f"{previous.msgtype} and {conn.msgtype}"
                )
            self.topics[conn.topic] = TopicInfo(
                name=conn.topic,
                msgtype=conn.msgtype,
                message_count=conn.msgcount + (previous.message_count if previous else 0),
                offered_qos=qos + (previous.offered_qos if previous else ()),
                known=conn.msgtype in self.typestore.types,
            )
        self.message_count = int(reader.message_count)
        self.start_ns: int | None = int(reader.start_time) if self.message_count else None
        self.end_ns: int | None = int(reader.end_time) - 1 if self.message_count else None

    def select(self, topics: Collection[str] | None) -> list[str]:
        """Fully qualified names of ``topics`` (all when None); BagError for one not in the bag."""
        if topics is None:
            return list(self.topics)
        names = [normalize_topic(topic) for topic in topics]
        missing = [name for name in names if name not in self.topics]
        if missing:
            raise BagError(
                f"{self.path}: no topic {', '.join(missing)} in the bag "
                f"(it has {', '.join(self.topics) or 'none'})"
            )
        return list(dict.fromkeys(names))

    def messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in log-time order.

        Raises
        ------
        BagError
            For a topic not in the bag, or records the storage cannot read.
        """
        wanted = set(self.select(topics))
        connections = [conn for conn in self._reader.connections if conn.topic in wanted]
        if not connections:
            return
        records = self._reader.messages(connections=connections)
        while True:
            try:
                conn, log_time_ns, data = next(records)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - any reader failure is a bad bag
                raise BagError(f"{self.path}: unreadable message data: {_one_line(exc)}") from None
            yield BagMessage(conn.topic, conn.msgtype, int(log_time_ns), bytes(data))

    def deserialize(self, message: BagMessage) -> Any:
        """The message as a rosbags object; BagError when its type or bytes cannot be decoded."""
        return deserialize(message.data, message.msgtype, self.typestore, where=str(self.path))

    def close(self) -> None:
        """Close the storage (idempotent)."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> Bag:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_bag(path: str | os.PathLike[str]) -> Bag:
    """Open a rosbag2 bag (directory with metadata.yaml, or a bare .mcap / .db3 file).

    Raises
    ------
    BagError
        When the path is missing, has no metadata.yaml, a storage file is missing or truncated,
        the metadata disagrees with the storage, or the reader refuses it; one line naming it.
    """
    bag_path = Path(path)
    if not bag_path.exists():
        raise BagError(f"{bag_path}: no such file or directory")
    files, version, storage = _storage_files(bag_path)
    for file in files:
        _check_storage_file(file)
    try:
        reader = Reader(bag_path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - whatever the reader raises, the bag is unusable
        raise BagError(f"{bag_path}: cannot read the bag: {_one_line(exc)}") from None
    try:
        _check_metadata_matches_storage(bag_path, reader)
        return Bag(bag_path, reader, storage, version)
    except BaseException:
        reader.close()
        raise


# --------------------------------------------------------------------------------------------
# Messages: decoding and stamp shifting
# --------------------------------------------------------------------------------------------


def deserialize(data: bytes, msgtype: str, typestore: Typestore, where: str = "bag") -> Any:
    """Decode CDR bytes; BagError (naming ``where``) for an unknown type or malformed bytes."""
    if msgtype not in typestore.types:
        raise BagError(f"{where}: message type {msgtype} is unknown (not a Jazzy type)")
    try:
        return typestore.deserialize_cdr(data, msgtype)
    except Exception as exc:  # noqa: BLE001 - malformed bytes
        raise BagError(f"{where}: cannot decode a {msgtype}: {_one_line(exc)}") from None


def has_header(msgtype: str, typestore: Typestore) -> bool:
    """Whether ``msgtype`` is a std_msgs/Header or has one as its top-level ``header`` field."""
    if msgtype == HEADER_TYPE:
        return True
    fielddef = typestore.fielddefs.get(msgtype)
    if fielddef is None:
        return False
    return any(
        name == "header" and len(desc) == 2 and desc[1] == HEADER_TYPE for name, desc in fielddef[1]
    )


def stamp_to_ns(stamp: Any) -> int:
    """Nanoseconds since the epoch of a builtin_interfaces/Time."""
    return int(stamp.sec) * NANOSECONDS_PER_SECOND + int(stamp.nanosec)


def ns_to_stamp(nanoseconds: int, typestore: Typestore) -> Any:
    """A builtin_interfaces/Time for nanoseconds since the epoch."""
    sec, nanosec = divmod(int(nanoseconds), NANOSECONDS_PER_SECOND)
    return typestore.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def shift_header_stamp(data: bytes, msgtype: str, offset_ns: int, typestore: Typestore) -> bytes:
    """CDR bytes with the top-level ``header.stamp`` moved by ``offset_ns``.

    Messages without a header come back unchanged (the same bytes), as do zero stamps, which
    mean "not set". A std_msgs/Header message has its own stamp moved.

    Raises
    ------
    BagError
        When the type cannot be decoded, or the shifted stamp would be negative or beyond
        builtin_interfaces/Time's range.
    """
    if offset_ns == 0 or not has_header(msgtype, typestore):
        return data
    message = deserialize(data, msgtype, typestore)
    header = message if msgtype == HEADER_TYPE else message.header
    stamp_ns = stamp_to_ns(header.stamp)
    if stamp_ns == 0:
        return data
    shifted = stamp_ns + offset_ns
    if not 0 <= shifted < 2**31 * NANOSECONDS_PER_SECOND:
        raise BagError(f"a {msgtype} stamp shifted by {offset_ns} ns leaves the range of Time")
    header.stamp = ns_to_stamp(shifted, typestore)
    return bytes(typestore.serialize_cdr(message, msgtype))


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def create_bag(
    path: str | os.PathLike[str],
    *,
    storage: str = DEFAULT_STORAGE,
    metadata_version: int = DEFAULT_METADATA_VERSION,
) -> Writer:
    """An opened rosbags Writer for a new bag directory: close it when done (it is open already,
    so it is not a context manager: entering one would open it again).

    The storage file is ``<directory name>.mcap`` or ``.db3``.

    Raises
    ------
    BagError
        For an unknown storage or version, an existing path or a directory that cannot be made.
    """
    bag_path = Path(path)
    if storage not in STORAGE_PLUGINS:
        raise BagError(f"{bag_path}: unknown storage {storage!r} (mcap or sqlite3)")
    if metadata_version not in WRITABLE_METADATA_VERSIONS:
        raise BagError(
            f"{bag_path}: cannot write metadata version {metadata_version} "
            f"(one of {', '.join(map(str, WRITABLE_METADATA_VERSIONS))})"
        )
    if bag_path.exists():
        raise BagError(f"{bag_path}: exists already; give a new directory")
    writer = Writer(
        bag_path,
        version=metadata_version,  # type: ignore[arg-type]
        storage_plugin=STORAGE_PLUGINS[storage],
    )
    try:
        writer.open()
    except Exception as exc:  # noqa: BLE001 - permission, missing parent, ...
        raise BagError(f"{bag_path}: cannot create the bag: {_one_line(exc)}") from None
    return writer


def add_topic(
    writer: Writer,
    topic: str,
    msgtype: str,
    typestore: Typestore,
    offered_qos: Sequence[Qos] = (RELIABLE_KEEP_LAST_10,),
) -> Connection:
    """Add a topic (CDR, its definition and type hash from the type store) to an open writer."""
    if msgtype not in typestore.types:
        raise BagError(f"{writer.path}: message type {msgtype} is unknown to the type store")
    return writer.add_connection(
        normalize_topic(topic),
        msgtype,
        typestore=typestore,
        serialization_format="cdr",
        offered_qos_profiles=list(offered_qos),
    )


def write_message(
    writer: Writer, connection: Connection, log_time_ns: int, message: Any, typestore: Typestore
) -> None:
    """Serialize ``message`` (a rosbags object of the connection's type) and write it."""
    writer.write(connection, int(log_time_ns), typestore.serialize_cdr(message, connection.msgtype))

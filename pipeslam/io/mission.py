"""``open_mission``: one recording, its streams and their roles, iterated in time order.

Streams are found by message type (:data:`pipeslam.io.rosmsgs.ROLE_BY_MSGTYPE`).
Where several topics of one role exist, the config key ``<role>.topic``
(``lidar.topic``, ``imu.topic``, ``encoder.topic``, ``ring.topic``,
``camera.topic``) picks one; without it, asking for that role's messages is a
:class:`~pipeslam.errors.ConfigError` naming the candidates.  A key naming a
topic that is not there is an :class:`~pipeslam.errors.InputError` when the
mission is opened.

:meth:`Mission.messages` yields one :class:`~pipeslam.types.Message` at a time
(bag order: receive time), so memory does not grow with the recording.  A
header stamp older than its stream's previous one is skipped with a warning
(counted in :attr:`Mission.skipped`) or stops with an ``InputError``, as
``reader.on_time_backwards`` says.
"""

from __future__ import annotations

import logging
from collections.abc import Collection, Iterator
from pathlib import Path
from types import TracebackType

from pipeslam.config import PipeslamConfig, load_config
from pipeslam.errors import ConfigError, InputError
from pipeslam.io.paths import MissionKind, find_mission_config, mission_kind, resolve_mission_path
from pipeslam.io.rosmsgs import role_of
from pipeslam.io.sources import BagSource, LogSource
from pipeslam.io.stream_notes import describe_streams
from pipeslam.types import Message, Role, StreamInfo

__all__ = ["Mission", "open_mission"]

log = logging.getLogger(__name__)
_USED_ROLES = (Role.LIDAR, Role.RING, Role.IMU, Role.ENCODER, Role.CAMERA)


class Mission:
    """An open recording.  Use :func:`open_mission`; close it (or use ``with``) when done."""

    def __init__(self, path: Path, kind: MissionKind, config: PipeslamConfig) -> None:
        self.path = path
        self.kind: MissionKind = kind
        self.config = config
        self.skipped: dict[str, int] = {}
        self._source: BagSource | LogSource = LogSource(path) if kind == "logs" else BagSource(path)
        try:
            self._topics = self._source.topics()
            self._selected, self._ambiguous, self._roles = self._select()
        except BaseException:
            self._source.close()
            raise
        self._streams: list[StreamInfo] | None = None

    def _role_of(self, msgtype: str, topic: str) -> Role:
        if self.kind == "logs":
            return LogSource.ROLES[topic]
        return role_of(msgtype)

    def _select(self) -> tuple[dict[Role, str], dict[Role, list[str]], dict[str, Role]]:
        by_role: dict[Role, list[str]] = {}
        roles: dict[str, Role] = {}
        for topic, msgtype, count in self._topics:
            role = self._role_of(msgtype, topic) if count > 0 else Role.UNUSED
            roles[topic] = role
            by_role.setdefault(role, []).append(topic)
        names = ", ".join(t for t, _, _ in self._topics) or "(none)"
        selected: dict[Role, str] = {}
        ambiguous: dict[Role, list[str]] = {}
        for role in _USED_ROLES:
            candidates = by_role.get(role, [])
            key: str | None = getattr(self.config, role.value).topic
            if key is not None:
                if key not in roles:
                    raise InputError(
                        f"{role.value}.topic {key!r} is not in {self.path} (topics: {names})"
                    )
                if roles[key] is not role:
                    raise InputError(
                        f"{role.value}.topic {key!r} in {self.path} is not a {role.value} stream"
                    )
                selected[role] = key
                for other in candidates:
                    if other != key:
                        roles[other] = Role.UNUSED
            elif len(candidates) == 1:
                selected[role] = candidates[0]
            elif candidates:
                ambiguous[role] = candidates
        if not selected and not ambiguous:
            raise InputError(f"{self.path}: no usable stream (topics: {names})")
        encoder = selected.get(Role.ENCODER)
        msgtypes = {t: m for t, m, _ in self._topics}
        if encoder and msgtypes[encoder] == "sensor_msgs/msg/JointState":
            if self.config.encoder.wheel_radius_m is None:
                raise ConfigError(
                    f"encoder.wheel_radius_m is needed to read JointState topic {encoder!r} of {self.path}"
                )
        return selected, ambiguous, roles

    @property
    def streams(self) -> list[StreamInfo]:
        """Every stream with its role, count, time span (bag receive time) and notes (computed once)."""
        if self._streams is None:
            self._streams = describe_streams(
                self._source, self._topics, self._roles, self._ambiguous, self.config
            )
        return self._streams

    def messages(self, roles: Collection[Role] | None = None) -> Iterator[Message]:
        """Records of the chosen stream of each of ``roles`` (default: every role present), in time order.

        Raises :class:`ConfigError` at once when a requested role has several
        topics and no ``<role>.topic`` key.
        """
        wanted = set(_USED_ROLES if roles is None else roles)
        unresolved = [r for r in _USED_ROLES if r in wanted and r in self._ambiguous]
        if unresolved:
            role = unresolved[0]
            raise ConfigError(
                f"{self.path}: {len(self._ambiguous[role])} {role.value} topics "
                f"({', '.join(self._ambiguous[role])}): set {role.value}.topic to one of them"
            )
        topics = {t for r, t in self._selected.items() if r in wanted}
        return self._checked(topics)

    def _checked(self, topics: set[str]) -> Iterator[Message]:
        last: dict[str, int] = {}
        stop = self.config.reader.on_time_backwards == "stop"
        for message in self._source.messages(topics, self.config):
            prev = last.get(message.topic)
            if prev is not None and message.t_ns < prev:
                text = f"{message.topic}: stamp {message.t_ns} ns is before the previous {prev} ns"
                if stop:
                    raise InputError(f"{text} (reader.on_time_backwards = stop)")
                self.skipped[message.topic] = self.skipped.get(message.topic, 0) + 1
                log.warning("%s; skipped", text)
                continue
            last[message.topic] = message.t_ns
            yield message

    def close(self) -> None:
        self._source.close()

    def __enter__(self) -> Mission:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_mission(path: Path, config: PipeslamConfig | None = None) -> Mission:
    """Open a ``.bag``, a ROS 2 bag folder, a ``.db3``/``.mcap`` file, a log folder or a simulate output.

    ``config`` None: the defaults merged with the mission's own ``mission.yaml``
    (:func:`find_mission_config`).  A given ``config`` is used as it is.
    """
    path = resolve_mission_path(Path(path))
    kind = mission_kind(path)
    if config is None:
        config = load_config(base=find_mission_config(path))
    return Mission(path, kind, config)

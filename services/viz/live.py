"""Foxglove live: bus messages served over foxglove-sdk's WebSocket server (``foxglove.sdk.v1``).

    server = LiveServer(port=8765, robot="phage", view=FoxgloveView.for_world(os.environ))
    server.log("proprioception", "cns/phage/sim/proprioception", payload, time.time_ns())
    server.stop()

Every bus key is served as it is (its protobuf schema advertised, so Foxglove plots any field, e.g. the CPG's r,
φ and m_p from ``cpg/state``), and beside it the view's Foxglove messages (``cns/<robot>/viz/...``: the 3D scene,
transforms, depth image, joint states, service logs). The scene is logged at start and again whenever a client
subscribes to it: a late joiner sees the robot and the terrain too. Open Foxglove, "Open connection", Foxglove
WebSocket, ``ws://HOST:PORT``, and import ``docs/foxglove_layout.json`` for the 3D view, the depth image and the
plots.
"""

from __future__ import annotations

import threading
from typing import Any

import foxglove
from google.protobuf.message import DecodeError, Message

from schemas import file_descriptor_set, message_class
from schemas.topics import Topic
from services.viz.view import SCENE, FoxgloveMessage, FoxgloveView, viz_key

DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port"""
PROTOBUF = "protobuf"


class LiveServer:
    """A foxglove-sdk WebSocket server of its own context: bus payloads in, channels advertised on first use."""

    def __init__(self, port: int, robot: str, view: FoxgloveView, host: str = "127.0.0.1", prefix: str = "cns") -> None:
        self.robot, self.prefix, self.view = robot, prefix, view
        self.context = foxglove.Context()
        self._channels: dict[str, foxglove.Channel] = {}
        self._lock = threading.Lock()  # the server's callback thread re-logs the scene
        self.scene_key = viz_key(prefix, robot, SCENE)
        server = self

        class _Listener(foxglove.ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:  # a late joiner gets the scene
                if channel.topic == server.scene_key:
                    server.log_viz(SCENE, view.scene(0), 0)

        self.server = foxglove.start_server(
            name=f"cns {robot}",
            host=host,
            port=port,
            capabilities=[],
            server_listener=_Listener(),
            context=self.context,
        )
        self.port = self.server.port
        self.log_viz(SCENE, view.scene(0), 0)  # advertised from the start: the 3D panel finds it at once

    def _channel(self, key: str, schema: foxglove.Schema) -> foxglove.Channel:
        ch = self._channels.get(key)
        if ch is None:
            ch = self._channels[key] = foxglove.Channel(
                key, message_encoding=PROTOBUF, schema=schema, context=self.context
            )
        return ch

    def log_viz(self, topic: str, msg: FoxgloveMessage, t_ns: int) -> None:
        """One Foxglove message on ``cns/<robot>/<topic>`` (``log_time`` 0: the server's receive time)."""
        with self._lock:
            ch = self._channel(viz_key(self.prefix, self.robot, topic), msg.get_schema())
            ch.log(msg.encode(), log_time=t_ns or None)

    def log(self, topic: Topic, key: str, payload: bytes, t_ns: int) -> bool:
        """A bus payload on its key, and the view's messages from it; False (nothing served) if it does not
        decode as the topic's message."""
        cls = message_class(topic.message)
        msg: Message = cls()
        try:
            msg.ParseFromString(payload)
        except (DecodeError, ValueError):
            return False
        with self._lock:
            ch = self._channels.get(key)
            if ch is None:  # the schema once per channel: a FileDescriptorSet is not cheap
                data = file_descriptor_set(cls)
                ch = self._channel(key, foxglove.Schema(name=cls.DESCRIPTOR.full_name, encoding=PROTOBUF, data=data))
            ch.log(payload, log_time=t_ns)
        service = key.split("/")[-2] if topic.name == "heartbeat" else ""
        for viz_topic, viz_msg in self.view.on_message(topic.name, msg, t_ns, service):
            self.log_viz(viz_topic, viz_msg, t_ns)
        return True

    @property
    def clients_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def stop(self) -> None:
        self.server.stop()

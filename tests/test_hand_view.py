"""The 3D hand: kinematics, a real viser scene, and the authorised proxy in front of it.

The proxy tests run the API in a real uvicorn server on a loopback port and talk to
it as a browser would: HTTP for viser's page, a WebSocket with viser's subprotocol at
the address viser's client derives from the page's address.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import msgspec
import numpy as np
import numpy.typing as npt
import pytest
import uvicorn
import viser
import viser.transforms as vtf
import zstandard
from fastapi import FastAPI
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from starlette.requests import HTTPConnection
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect as ws_connect
from websockets.sync.connection import Connection
from websockets.typing import Subprotocol

from backend.hand.guard import PROXY_HEADER, proxy_headers
from backend.hand.kinematics import (
    DEFAULT_FINGER_LENGTHS_MM,
    JOINT_FRACTIONS,
    PHALANX_FRACTIONS,
    finger_segment_poses,
    hand_geometry,
)
from backend.hand.meshes import superellipsoid_mesh, tapered_tube_mesh
from backend.hand.proxy import CLINICAL_STYLE, hand_view_router
from backend.hand.registry import HandViews
from backend.hand.scene import HandScene
from pamcore.exceptions import ParameterError
from pamcore.parameters import finger_index

INDEX = finger_index("index")
THUMB = finger_index("thumb")
VISER_SUBPROTOCOL = Subprotocol(f"viser-v{viser.__version__}")
TIMEOUT_S = 5.0


def _rotation(wxyz: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.asarray(vtf.SO3(wxyz=wxyz).as_matrix(), dtype=np.float64)


# ---------------------------------------------------------------- kinematics


def test_zero_bend_gives_straight_fingers_as_long_as_asked() -> None:
    pose = finger_segment_poses(np.zeros(5), DEFAULT_FINGER_LENGTHS_MM, "right")
    geometry = hand_geometry(DEFAULT_FINGER_LENGTHS_MM)
    lengths_m = DEFAULT_FINGER_LENGTHS_MM / 1000.0
    base = pose.joint_positions_m[:, 0]
    reach = pose.fingertip_positions_m - base
    np.testing.assert_allclose(np.linalg.norm(reach, axis=1), lengths_m, rtol=1e-12)
    # Every joint on the straight line from the first joint along the finger.
    np.testing.assert_allclose(reach / lengths_m[:, None], geometry.base_x_axes, atol=1e-12)
    # The four fingers point straight ahead (+x); the thumb is turned towards +y.
    np.testing.assert_allclose(reach[1:] / lengths_m[1:, None], [[1.0, 0.0, 0.0]] * 4, atol=1e-12)
    assert reach[THUMB, 1] > 0.0


def test_a_90_degree_bend_curls_the_index_finger_towards_the_palm() -> None:
    length_mm = 90.0
    lengths = DEFAULT_FINGER_LENGTHS_MM.copy()
    lengths[INDEX] = length_mm
    bend = np.zeros(5)
    bend[INDEX] = np.pi / 2
    pose = finger_segment_poses(bend, lengths, "right")

    # Planar chain in the x-z plane: segment k points at -phi_k below +x,
    # phi_k the sum of the joint shares up to k.
    phalanges_m = length_mm / 1000.0 * PHALANX_FRACTIONS[INDEX]
    phi = np.cumsum(JOINT_FRACTIONS[INDEX]) * np.pi / 2
    expected = np.array(
        [np.sum(phalanges_m * np.cos(phi)), 0.0, -np.sum(phalanges_m * np.sin(phi))]
    )
    reach = pose.fingertip_positions_m[INDEX] - pose.joint_positions_m[INDEX, 0]
    np.testing.assert_allclose(reach, expected, atol=1e-12)
    # The distal segment ends up pointing straight down, into the palm side.
    np.testing.assert_allclose(
        _rotation(pose.segment_wxyzs[INDEX, 2])[:, 0], [0, 0, -1], atol=1e-12
    )
    assert reach[2] < -0.5 * length_mm / 1000.0
    # The other fingers did not move.
    straight = finger_segment_poses(np.zeros(5), lengths, "right")
    others = [i for i in range(5) if i != INDEX]
    np.testing.assert_allclose(
        pose.fingertip_positions_m[others], straight.fingertip_positions_m[others]
    )


def test_a_bent_thumb_moves_across_the_palm() -> None:
    straight = finger_segment_poses(np.zeros(5), DEFAULT_FINGER_LENGTHS_MM, "right")
    bent = finger_segment_poses(np.full(5, np.pi / 2), DEFAULT_FINGER_LENGTHS_MM, "right")
    moved = bent.fingertip_positions_m[THUMB] - straight.fingertip_positions_m[THUMB]
    assert moved[1] < 0.0  # towards the fingers
    assert moved[2] < 0.0  # towards the palm side


@given(bend=arrays(np.float64, 5, elements=st.floats(-np.pi, np.pi)))
@settings(max_examples=50, deadline=None)
def test_left_is_the_mirror_of_right(bend: npt.NDArray[np.float64]) -> None:
    right = finger_segment_poses(bend, DEFAULT_FINGER_LENGTHS_MM, "right")
    left = finger_segment_poses(bend, DEFAULT_FINGER_LENGTHS_MM, "left")
    mirror = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(left.joint_positions_m, right.joint_positions_m @ mirror)
    np.testing.assert_allclose(left.segment_positions_m, right.segment_positions_m @ mirror)
    np.testing.assert_allclose(left.fingertip_positions_m, right.fingertip_positions_m @ mirror)
    for q_left, q_right in zip(
        left.segment_wxyzs.reshape(-1, 4), right.segment_wxyzs.reshape(-1, 4), strict=True
    ):
        # A reflected rotation is M R M (a proper rotation again).
        np.testing.assert_allclose(
            _rotation(q_left), mirror @ _rotation(q_right) @ mirror, atol=1e-12
        )


@given(
    bend=arrays(np.float64, 5, elements=st.floats(-np.pi, np.pi)),
    lengths=arrays(np.float64, 5, elements=st.floats(20.0, 250.0)),
    side=st.sampled_from(["left", "right"]),
)
@settings(max_examples=100, deadline=None)
def test_segments_keep_their_lengths_and_point_along_themselves(
    bend: npt.NDArray[np.float64], lengths: npt.NDArray[np.float64], side: str
) -> None:
    pose = finger_segment_poses(bend, lengths, "left" if side == "left" else "right")
    ends = np.concatenate([pose.joint_positions_m[:, 1:], pose.fingertip_positions_m[:, None]], 1)
    steps = ends - pose.joint_positions_m
    np.testing.assert_allclose(
        np.linalg.norm(steps, axis=-1), lengths[:, None] / 1000.0 * PHALANX_FRACTIONS, rtol=1e-9
    )
    np.testing.assert_allclose(np.linalg.norm(pose.segment_wxyzs, axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(pose.segment_positions_m, pose.joint_positions_m + steps / 2)
    for step, wxyz in zip(steps.reshape(-1, 3), pose.segment_wxyzs.reshape(-1, 4), strict=True):
        np.testing.assert_allclose(_rotation(wxyz)[:, 0], step / np.linalg.norm(step), atol=1e-9)


def test_a_missing_reading_spoils_only_its_finger() -> None:
    bend = np.array([0.1, np.nan, 0.3, 0.4, 0.5])
    pose = finger_segment_poses(bend, DEFAULT_FINGER_LENGTHS_MM, "right")
    assert np.isnan(pose.fingertip_positions_m[INDEX]).all()
    assert np.isfinite(np.delete(pose.fingertip_positions_m, INDEX, axis=0)).all()


@pytest.mark.parametrize(
    ("bend", "lengths", "side", "field"),
    [
        (np.zeros(4), DEFAULT_FINGER_LENGTHS_MM, "right", "bend_rad"),
        (np.zeros(5), DEFAULT_FINGER_LENGTHS_MM / 1000.0, "right", "finger_lengths_mm"),
        (np.zeros(5), [60.0, 80.0, np.nan, 80.0, 60.0], "right", "finger_lengths_mm"),
        (np.zeros(5), DEFAULT_FINGER_LENGTHS_MM, "both", "side"),
    ],
)
def test_bad_arguments_name_their_field(
    bend: npt.ArrayLike, lengths: npt.ArrayLike, side: Any, field: str
) -> None:
    with pytest.raises(ParameterError) as raised:
        finger_segment_poses(bend, lengths, side)
    assert raised.value.field == field


# ---------------------------------------------------------- viser's wire format


def _decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """Messages of one server->client frame, arrays as flat numpy arrays.

    Layout from viser/infra/_infra.py ``_message_producer``: uncompressed and
    compressed msgpack sizes (8 bytes each, little-endian), zstd msgpack, then the
    binary buffers, each 8-byte aligned, in place of ``{"__binary_index": i}`` dicts.
    """
    inner_size = int.from_bytes(frame[0:8], "little")
    compressed_size = int.from_bytes(frame[8:16], "little")
    offset = 16 + compressed_size
    inner = zstandard.ZstdDecompressor().decompress(frame[16:offset], max_output_size=inner_size)
    payload = msgspec.msgpack.decode(inner)
    buffers: list[bytes] = []
    for size in payload["binaryBufferLengths"]:
        offset += (8 - offset % 8) % 8
        buffers.append(frame[offset : offset + size])
        offset += size

    def resolve(value: Any) -> Any:
        if isinstance(value, dict):
            if "__binary_index" in value:
                return np.frombuffer(buffers[value["__binary_index"]], dtype=value["dtype"])
            return {k: resolve(v) for k, v in value.items()}
        if isinstance(value, list):
            return [resolve(v) for v in value]
        return value

    messages: list[dict[str, Any]] = resolve(payload["messages"])
    return messages


def _messages_until(ws: Connection, done: Callable[[dict[str, Any]], bool]) -> list[dict[str, Any]]:
    """Receive and decode messages until one satisfies ``done`` (which is included)."""
    received: list[dict[str, Any]] = []
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        frame = ws.recv(timeout=TIMEOUT_S)
        assert isinstance(frame, bytes), "viser sends binary frames"
        for message in _decode_frame(frame):
            received.append(message)
            if done(message):
                return received
    raise AssertionError(f"no such message in {[m['type'] for m in received]}")


def _measured_moved(message: dict[str, Any]) -> bool:
    return bool(
        message["type"] == "SceneNodeUpdateMessage"
        and message["name"] == "/hand/measured/phalanges"
        and "batched_positions" in message["updates"]
    )


def _replay_done(message: dict[str, Any]) -> bool:
    return bool(message["type"] == "ReplayDoneMessage")


def _created(messages: list[dict[str, Any]], name: str) -> dict[str, Any]:
    found = [m for m in messages if m["type"] == "BatchedMeshesMessage" and m["name"] == name]
    assert found, f"{name} was not created"
    return found[-1]


def _wait_until(condition: Callable[[], bool]) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


# ------------------------------------------------------------------ the scene


@pytest.fixture
def scene() -> Iterator[HandScene]:
    hand = HandScene("127.0.0.1", 0)
    yield hand
    hand.stop()


def test_show_holds_a_finger_without_reading(scene: HandScene) -> None:
    assert scene.port > 0
    scene.show(np.full(5, 0.2), np.full(5, 0.4))
    scene.show(np.array([np.nan, 0.5, np.nan, 0.6, np.nan]), np.full(5, np.nan))
    np.testing.assert_array_equal(scene.measured_rad, [0.2, 0.5, 0.2, 0.6, 0.2])
    np.testing.assert_array_equal(scene.desired_rad, np.full(5, 0.4))
    scene.show(np.full(5, np.nan), None)  # no trajectory: the ghost is hidden
    np.testing.assert_array_equal(scene.measured_rad, [0.2, 0.5, 0.2, 0.6, 0.2])
    with pytest.raises(ParameterError):
        scene.show(np.zeros(3), None)


def test_set_hand_rebuilds_what_a_browser_receives(scene: HandScene) -> None:
    small = np.array([90.0, 70.0, 80.0, 75.0, 60.0])
    scene.show(np.full(5, 0.3), np.full(5, 0.6))
    scene.set_hand(small, "left")
    assert scene.side == "left"
    geometry = hand_geometry(small)

    with ws_connect(
        f"ws://127.0.0.1:{scene.port}",
        subprotocols=[VISER_SUBPROTOCOL],
        additional_headers=proxy_headers(),  # as the proxy connects (backend.hand.guard)
        proxy=None,
    ) as ws:
        messages = _messages_until(ws, _replay_done)
    pose = finger_segment_poses(np.full(5, 0.3), small, "left")
    phalanges = _created(messages, "/hand/measured/phalanges")["props"]
    scales = phalanges["batched_scales"].reshape(-1, 3)
    assert scales.shape == (15, 3)  # length, radius, radius of each phalanx
    np.testing.assert_allclose(scales[:, 0], geometry.phalanx_lengths_m.reshape(-1), rtol=1e-6)
    np.testing.assert_allclose(scales[:, 1], geometry.joint_radii_m[:, :-1].reshape(-1), rtol=1e-6)
    np.testing.assert_allclose(
        phalanges["batched_positions"].reshape(-1, 3),
        pose.segment_positions_m.reshape(-1, 3),
        atol=1e-6,
    )
    joints = _created(messages, "/hand/measured/joints")["props"]
    expected_joints = np.concatenate(
        [pose.joint_positions_m, pose.fingertip_positions_m[:, None]], axis=1
    )
    np.testing.assert_allclose(
        joints["batched_positions"].reshape(-1, 3), expected_joints.reshape(-1, 3), atol=1e-6
    )
    np.testing.assert_allclose(joints["batched_scales"], geometry.joint_radii_m.reshape(-1))
    palm = [m for m in messages if m["type"] == "MeshMessage" and m["name"] == "/hand/palm"]
    assert palm, "the palm was not created"
    extent = np.ptp(palm[-1]["props"]["vertices"].reshape(-1, 3), axis=0)
    np.testing.assert_allclose(extent, geometry.palm_size_m, rtol=1e-3)
    for part in ("phalanges", "joints"):
        ghost = _created(messages, f"/hand/desired/{part}")
        assert ghost["props"]["opacity"] == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("headers", "why"),
    [
        ({}, "nothing: any local process"),
        ({PROXY_HEADER: "guessed"}, "a wrong secret"),
        ({"Origin": "http://127.0.0.1:8000"}, "a page in a browser, the secret unknown"),
        ({"Origin": "http://evil.example"}, "a page of another site"),
    ],
)
def test_only_the_proxy_reaches_a_scene(
    scene: HandScene, headers: dict[str, str], why: str
) -> None:
    url = f"ws://127.0.0.1:{scene.port}"
    with pytest.raises(InvalidStatus) as refused:
        ws_connect(
            url,
            subprotocols=[VISER_SUBPROTOCOL],
            additional_headers=headers,
            proxy=None,
            open_timeout=TIMEOUT_S,
        )
    assert refused.value.response.status_code == 403, why
    page = httpx.get(f"http://127.0.0.1:{scene.port}/", headers=headers, trust_env=False)
    assert page.status_code == 403, why
    assert "through pamdash's API only" in page.text
    # A page's Origin is refused even with the secret: the proxy sends none.
    with_origin = {**proxy_headers(), "Origin": "http://127.0.0.1:8000"}
    assert (
        httpx.get(
            f"http://127.0.0.1:{scene.port}/", headers=with_origin, trust_env=False
        ).status_code
        == 403
    )
    # With the secret alone, viser answers: its client page.
    served = httpx.get(f"http://127.0.0.1:{scene.port}/", headers=proxy_headers(), trust_env=False)
    assert served.status_code == 200 and "<html" in served.text[:1000].lower()


@pytest.mark.parametrize(
    ("mesh", "tube"),
    [
        (superellipsoid_mesh(np.ones(3)), False),
        (superellipsoid_mesh([0.04, 0.03, 0.01], 0.35), False),
        (tapered_tube_mesh(0.88), True),
    ],
    ids=["sphere", "palm", "phalanx"],
)
def test_meshes_face_outwards(
    mesh: tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]], tube: bool
) -> None:
    """Every triangle's normal points away from the centre (from the axis, for the
    tube): the renderer draws front faces only and would show the hand inside out."""
    vertices, faces = mesh
    corners = vertices[faces].astype(np.float64)  # (F, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = np.linalg.norm(normals, axis=1)
    real = area > 1e-12 * area.max()  # the poles' degenerate triangles have no direction
    outward = corners.mean(axis=1)
    if tube:
        outward[:, 0] = 0.0
    assert np.all(np.einsum("ij,ij->i", normals[real], outward[real]) > 0.0)


def test_views_start_scenes_only_when_asked() -> None:
    views = HandViews(base_port=0)
    try:
        assert views.get(7) is None
        first = views.scene(7)
        assert views.scene(7) is first
        assert views.get(7) is first
        assert views.ports() == {7: first.port}
        with pytest.raises(ParameterError):
            views.scene(-1)
    finally:
        views.stop_all()
    assert views.ports() == {}
    with pytest.raises(ParameterError):
        HandViews(host="0.0.0.0")
    with pytest.raises(ParameterError):
        HandScene("127.0.0.1", 0, side="both")  # type: ignore[arg-type]


# ------------------------------------------------------------------ the proxy

SESSION_COOKIE = {"Cookie": "pamdash_session=nurse-on-duty"}
PERMITTED_STATIONS = {1, 2, 4}  # 2 has no scene; 4 is stopped by one test


async def _authorise(connection: HTTPConnection, station_id: int) -> int | None:
    if connection.cookies.get("pamdash_session") != "nurse-on-duty":
        return 401
    return None if station_id in PERMITTED_STATIONS else 403


@dataclass
class Proxied:
    base_url: str
    views: HandViews

    def page(self, station_id: int) -> str:
        return f"{self.base_url}/api/v1/stations/{station_id}/view/"


def _socket_url_of_page(page_url: str) -> str:
    """What viser's client connects to (App.tsx, getDefaultServerFromUrl)."""
    url = page_url.replace("http://", "ws://").replace("https://", "wss://").split("?")[0]
    return url.removesuffix("/")


@pytest.fixture(scope="module")
def proxied() -> Iterator[Proxied]:
    views = HandViews(base_port=0)
    views.scene(1)
    views.scene(4)
    app = FastAPI()
    app.include_router(hand_view_router(views, _authorise), prefix="/api/v1")
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="off")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="uvicorn-test", daemon=True)
    thread.start()
    try:
        _wait_until(lambda: server.started)
        port = server.servers[0].sockets[0].getsockname()[1]
        yield Proxied(f"http://127.0.0.1:{port}", views)
    finally:
        server.should_exit = True
        thread.join(TIMEOUT_S)
        views.stop_all()
    assert not thread.is_alive()


def test_the_page_comes_through_for_an_authorised_browser(proxied: Proxied) -> None:
    with httpx.Client(trust_env=False, timeout=TIMEOUT_S) as client:
        response = client.get(proxied.page(1), headers=SESSION_COOKIE)
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/html")
        assert response.headers["content-encoding"] == "gzip"  # passed through compressed
        assert "<html" in response.text[:1000].lower()
        # viser's own interface is hidden from therapists: the style sits in the head.
        head = response.text[: response.text.lower().index("</head>")]
        assert CLINICAL_STYLE in head
        assert ".mantine-Notifications-root" in CLINICAL_STYLE
        plain = client.get(
            proxied.page(1), headers={**SESSION_COOKIE, "Accept-Encoding": "identity"}
        )
        assert "content-encoding" not in plain.headers
        assert plain.text == response.text
        # Without the slash the page is redirected to it: the client derives its
        # WebSocket address from the page's.
        bare = client.get(proxied.page(1).removesuffix("/"), headers=SESSION_COOKIE)
        assert bare.status_code in (307, 308)
        assert bare.headers["location"].endswith("/api/v1/stations/1/view/")
        # Other paths go to viser as they are, re-encoded.
        for missing in ("nothing-here.js", "a%3Fb", "..%2F..%2Fetc%2Fpasswd"):
            other = client.get(proxied.page(1) + missing, headers=SESSION_COOKIE)
            assert other.status_code == 404, missing


def test_unauthorised_and_unknown_stations_are_refused(proxied: Proxied) -> None:
    with httpx.Client(trust_env=False, timeout=TIMEOUT_S) as client:
        anonymous = client.get(proxied.page(1))
        assert anonymous.status_code == 401
        assert anonymous.json() == {"detail": "not authorised to view station 1"}
        assert client.get(proxied.page(3), headers=SESSION_COOKIE).status_code == 403
        assert client.get(proxied.page(2), headers=SESSION_COOKIE).status_code == 404
    assert proxied.views.get(2) is None  # the proxy never starts a scene

    for station, headers, status in (
        (1, None, 401),
        (3, SESSION_COOKIE, 403),
        (2, SESSION_COOKIE, 404),
    ):
        with pytest.raises(InvalidStatus) as refused:
            ws_connect(
                _socket_url_of_page(proxied.page(station)),
                subprotocols=[VISER_SUBPROTOCOL],
                additional_headers=headers,
                proxy=None,
                open_timeout=TIMEOUT_S,
            )
        assert refused.value.response.status_code == status


def test_the_websocket_is_piped_both_ways(proxied: Proxied) -> None:
    scene = proxied.views.scene(1)
    with ws_connect(
        _socket_url_of_page(proxied.page(1)),
        subprotocols=[VISER_SUBPROTOCOL],
        additional_headers=SESSION_COOKIE,
        proxy=None,
        open_timeout=TIMEOUT_S,
        max_size=None,
    ) as ws:
        assert ws.subprotocol == VISER_SUBPROTOCOL
        # viser's first messages: its replay of the scene, the hands included.
        replay = _messages_until(ws, _replay_done)
        _created(replay, "/hand/measured/phalanges")
        _created(replay, "/hand/desired/joints")

        # Before viser counts the browser, a pose shown is kept, not sent.
        scene.show(np.full(5, 0.7), None)
        np.testing.assert_array_equal(scene.measured_rad, np.full(5, 0.7))
        # The browser's messages reach viser: a camera pose, which its client sends as
        # soon as it has connected ...
        camera = {
            "type": "ViewerCameraMessage",
            "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": [0.1, 0.2, 0.3],
            "fov": 1.0,
            "near": 0.01,
            "far": 10.0,
            "image_height": 480,
            "image_width": 640,
            "look_at": [0.0, 0.0, 0.0],
            "up_direction": [0.0, 0.0, 1.0],
        }
        ws.send(msgspec.msgpack.encode(camera))
        _wait_until(lambda: scene.viewer_count == 1)  # viser counts a client from its camera
        _wait_until(
            lambda: any(
                np.allclose(client.camera.position, [0.1, 0.2, 0.3])
                for client in scene.server.get_clients().values()
            )
        )
        # ... on which it is sent the pose kept meanwhile, with no new one shown ...
        _messages_until(ws, _measured_moved)
        # ... and live updates reach the browser.
        scene.show(np.full(5, 1.0), np.full(5, 1.2))
        _messages_until(ws, _measured_moved)
    # Closing the browser's side closes viser's.
    _wait_until(lambda: scene.viewer_count == 0)


def test_stopping_a_scene_closes_the_browsers_socket(proxied: Proxied) -> None:
    scene = proxied.views.scene(4)
    with ws_connect(
        _socket_url_of_page(proxied.page(4)),
        subprotocols=[VISER_SUBPROTOCOL],
        additional_headers=SESSION_COOKIE,
        proxy=None,
        open_timeout=TIMEOUT_S,
        max_size=None,
    ) as ws:
        _messages_until(ws, _replay_done)
        scene.stop()
        with pytest.raises(ConnectionClosed):
            while True:
                ws.recv(timeout=TIMEOUT_S)
    with httpx.Client(trust_env=False, timeout=TIMEOUT_S) as client:
        gone = client.get(proxied.page(4), headers=SESSION_COOKIE)
    assert gone.status_code == 502


def test_viser_refusing_a_client_reaches_the_browser_with_its_close_code(
    proxied: Proxied,
) -> None:
    with (
        ws_connect(
            _socket_url_of_page(proxied.page(1)),
            subprotocols=[Subprotocol("viser-v0.0.0")],
            additional_headers=SESSION_COOKIE,
            proxy=None,
            open_timeout=TIMEOUT_S,
        ) as ws,
        pytest.raises(ConnectionClosed) as closed,
    ):
        ws.recv(timeout=TIMEOUT_S)
    assert closed.value.rcvd is not None
    assert closed.value.rcvd.code == 1002  # viser's "version mismatch"

"""The bridge's wire formats: SimTwo's text convention, the ZeroMQ messages, image formats,
and the newest-first backlog."""

from __future__ import annotations

import json
import math
import re
import socket
import struct
import threading
import zlib

import numpy as np
import pytest

from bridge import images, protocol
from bridge.backlog import Backlog, Job
from bridge.cli import endpoints_from_args
from bridge.client import Client
from bridge.images import decode_image, encode_image, rgb_to_simtwo_frame, simtwo_frame_to_rgb
from bridge.origin import UdpPeer
from bridge.protocol import Reply, Request
from bridge.textproto import ProtocolError
from scenes import Pose2D


def simtwo_decode(text: str, name: str, default: float) -> float:
    """SimTwo's scripts' DecodeDoubleDef: the text put in a TStringList (split on CR LF, CR or
    LF), IndexOf(name) (case-insensitive, first match), StrToFloat of the line after it."""
    lines = re.split(r"\r\n|\r|\n", text)
    if lines and lines[-1] == "":
        lines.pop()  # the break after the last line starts no new line
    lower = [line.lower() for line in lines]
    if name.lower() not in lower:
        return default
    i = lower.index(name.lower())
    return float(lines[i + 1]) if i + 1 < len(lines) else default


def test_requests_are_written_byte_for_byte_as_simtwo_scripts_write_them() -> None:
    data = Client.udp_request(12, (0.25, -0.0000123, 3.14159265))
    assert data == (
        b"seq\r\n12\r\n\r\nx\r\n0.25\r\n\r\ny\r\n-1.23e-05\r\n\r\ntheta\r\n3.14159\r\n\r\n"
    )


def test_a_simtwo_style_decoder_reads_replies() -> None:
    reply = Reply(seq=3, x=0.1234567, y=-0.5, theta=-3.0, valid=True, markers=2, ms=4.2,
                  age_ms=1.25)  # fmt: skip
    text = protocol.encode_udp(reply).decode("ascii")
    assert simtwo_decode(text, "SEQ", -1) == 3
    assert simtwo_decode(text, "x", 0) == pytest.approx(0.123457)
    assert simtwo_decode(text, "Theta", 0) == -3.0
    assert simtwo_decode(text, "valid", 0) == 1
    assert simtwo_decode(text, "markers", 0) == 2
    assert simtwo_decode(text, "age_ms", 0) == 1.25
    assert simtwo_decode(text, "error", -7) == -7
    assert protocol.decode_udp_reply(text.encode()) == Reply(
        seq=3, x=0.123457, y=-0.5, theta=-3.0, valid=True, markers=2, ms=4.2, age_ms=1.25
    )


def test_error_replies_keep_the_layout_whatever_the_message() -> None:
    data = protocol.encode_udp(protocol.error_reply(5, "two\r\nlines\x00 and\ttabs ü"))
    assert data == b"seq\r\n5\r\n\r\nerror\r\ntwo lines? and tabs ?\r\n\r\n"
    assert protocol.encode_udp(protocol.error_reply(None, "")) == b"error\r\n-\r\n\r\n"


@pytest.mark.parametrize(
    "data",
    [
        b"seq\r\n1\r\n\r\nx\r\n0.5\r\n\r\ny\r\n-2\r\n\r\ntheta\r\n1e-3\r\n\r\n",  # SimTwo
        b"seq\n1\nx\n0.5\ny\n-2\ntheta\n1E-3\n",  # LF, no blank lines (CartPole's Python side)
        b"SEQ\r1\rX\r+0.5\rY\r-2.\rTHETA\r.001\r",  # CR only, upper case
        b"seq\r\n1\r\n\r\nx\r\n0.5\r\n\r\ny\r\n-2\r\n\r\ntheta\r\n0.001\r\n\r\nx\r\n9\r\n\r\n",
    ],
)
def test_request_layouts_simtwo_accepts(data: bytes) -> None:
    assert protocol.parse_udp(data) == Request(seq=1, pose=Pose2D(0.5, -2.0, 0.001))


@pytest.mark.parametrize(
    ("data", "message", "seq"),
    [
        (b"\x00\x01binary\xff", "not text", None),
        (b"seq\n1\nx\n0.5\n" * 200, "more than 1500", None),
        (b"\r\n\r\n", "no fields", None),
        (b"x\n1\ny\n2\ntheta\n3\n", "missing field 'seq'", None),
        (b"seq\n1.5\n", "'seq': '1.5' is not an integer", None),
        (b"seq\n-1\n", "outside", None),
        (b"seq\n4\nx\n0,5\ny\n0\ntheta\n0\n", "use '.' as the decimal separator", 4),
        (b"seq\n4\nx\nnan\ny\n0\ntheta\n0\n", "'nan' is not a decimal number", 4),
        (b"seq\n4\nx\ninf\ny\n0\ntheta\n0\n", "'inf' is not a decimal number", 4),
        (b"seq\n4\nx\n1e999\ny\n0\ntheta\n0\n", "not finite", 4),
        (b"seq\n4\nx\n1_000\ny\n0\ntheta\n0\n", "not a decimal number", 4),
        (b"seq\n4\nx\n0.1\n", "pose incomplete: x without y, theta", 4),
        (b"seq\n4\nspeed\n0.1\n", "unknown field 'speed'", 4),
        (b"seq\n4\nx\n", "field 'x' has no value", None),
        (b"seq\n4\nx y\n1\n", "'x y' is not a field name", None),
    ],
)
def test_bad_requests_say_what_is_wrong(data: bytes, message: str, seq: int | None) -> None:
    with pytest.raises(ProtocolError, match=re.escape(message)) as info:
        protocol.parse_udp(data)
    assert info.value.seq == seq


def test_requests_with_odometry() -> None:
    data = Client.udp_request(3, None, (12, -4))
    assert data == b"seq\r\n3\r\n\r\nodo_left\r\n12\r\n\r\nodo_right\r\n-4\r\n\r\n"
    assert protocol.parse_udp(data) == Request(seq=3, odometry=(12, -4))
    with pytest.raises(ProtocolError, match="odometry incomplete: odo_left without"):
        protocol.parse_udp(b"seq\n3\nodo_left\n12\n")
    with pytest.raises(ProtocolError, match=re.escape("'odo_right': '1.5' is not an integer")):
        protocol.parse_udp(b"seq\n3\nodo_left\n12\nodo_right\n1.5\n")
    head = b'{"seq": 4, "odo_left": 1, "odo_right": 2, "pose": {"x": 0, "y": 0, "theta": 0}}'
    assert protocol.parse_zmq([head]).odometry == (1, 2)
    with pytest.raises(ProtocolError, match="'odo_right' must be an integer count"):
        protocol.parse_zmq([b'{"seq": 4, "odo_left": 1, "odo_right": 2.5}'])
    reply = Reply(seq=1, x=0.5, y=0.25, theta=1.0, valid=True, markers=1, ms=3.0, age_ms=2.0,
                  filtered=Pose2D(0.49, 0.26, 0.99))  # fmt: skip
    text = protocol.encode_udp(reply).decode()
    assert simtwo_decode(text, "fx", 0) == 0.49 and simtwo_decode(text, "ftheta", 0) == 0.99
    assert protocol.decode_udp_reply(text.encode()) == reply
    assert protocol.decode_zmq_reply(protocol.encode_zmq(reply)) == reply


def test_zmq_requests() -> None:
    head = json.dumps({"seq": 9, "pose": {"x": 0.1, "y": -0.2, "theta": 3}}).encode()
    assert protocol.parse_zmq([head]) == Request(seq=9, pose=Pose2D(0.1, -0.2, 3.0))
    head = json.dumps({"seq": 9, "format": "rgb24", "width": 4, "height": 3}).encode()
    assert protocol.parse_zmq([head, b"x" * 36]) == Request(9, None, b"x" * 36, "rgb24", 4, 3)
    assert protocol.parse_zmq([b'{"seq": 1}']) == Request(seq=1)


@pytest.mark.parametrize(
    ("parts", "message"),
    [
        ([], "1 or 2 parts"),
        ([b"{}", b"", b""], "1 or 2 parts"),
        ([b"\xff"], "not JSON"),
        ([b"[" * 3000 + b"]" * 3000], "more than 4096"),
        ([b"[" * 2000 + b"]" * 2000], "not JSON"),
        ([b"[1]"], "not a JSON object"),
        ([b'{"seq": "1"}'], "'seq' must be an integer"),
        ([b'{"seq": true}'], "'seq' must be an integer"),
        ([b'{"seq": 1, "pose": {"x": NaN, "y": 0, "theta": 0}}'], "finite"),
        ([b'{"seq": 1, "pose": [0, 0, 0]}'], "'pose' must be an object"),
        ([b'{"seq": 1, "pose": {"x": 0, "y": 0, "theta": 0}}', b"img"], "not both"),
        ([b'{"seq": 1, "format": "bmp"}', b"img"], "unknown image format 'bmp'"),
        ([b'{"seq": 1, "format": "png"}'], "no image part"),
        ([b'{"seq": 1}', b"img"], "needs a 'format'"),
        ([b'{"seq": 1, "format": "rgb24", "width": 2.5}', b"i"], "'width' must be an integer"),
        ([b'{"seq": 1, "colour": "red"}'], "unknown header field 'colour'"),
    ],
)
def test_bad_zmq_requests_say_what_is_wrong(parts: list[bytes], message: str) -> None:
    with pytest.raises(ProtocolError, match=re.escape(message)):
        protocol.parse_zmq(parts)


def test_zmq_replies_are_json_without_nan() -> None:
    reply = Reply(seq=1, x=0.5, y=0.25, theta=1.0, valid=False, markers=0, ms=3.0, age_ms=2.0)
    data = protocol.encode_zmq(reply)
    assert json.loads(data)["valid"] is False
    assert protocol.decode_zmq_reply(data) == reply
    with pytest.raises(ValueError):
        protocol.encode_zmq(Reply(seq=1, x=math.nan, y=0, theta=0, valid=True, markers=1,
                                  ms=0, age_ms=0))  # fmt: skip


def test_simtwo_frames_are_bgra_bottom_row_first() -> None:
    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[0, 0] = (10, 20, 30)  # top left
    rgb[479, 1] = (40, 50, 60)  # bottom row, second pixel
    data = rgb_to_simtwo_frame(rgb)
    assert len(data) == 640 * 480 * 4
    assert data[4:8] == bytes((60, 50, 40, 255))  # the bottom row comes first, B G R A
    assert data[479 * 640 * 4 : 479 * 640 * 4 + 3] == bytes((30, 20, 10))
    # The conversion spec §3.6 gives for Python receivers:
    spec = np.frombuffer(data, np.uint8).reshape(480, 640, 4)[::-1, :, 2::-1]
    assert np.array_equal(spec, rgb)
    assert np.array_equal(simtwo_frame_to_rgb(data), rgb)
    with pytest.raises(ProtocolError, match="1228800 bytes, this one 1228796"):
        simtwo_frame_to_rgb(data[:-4])


@pytest.mark.parametrize("fmt", ["png", "jpeg", "rgb24", "simtwo-bgra"])
def test_image_formats_round_trip(fmt: str) -> None:
    rng = np.random.default_rng(0)
    rgb = np.repeat(np.repeat(rng.integers(0, 256, (12, 16, 3), dtype=np.uint8), 8, 0), 8, 1)
    out = decode_image(encode_image(rgb, fmt, quality=95), fmt, 128, 96)
    assert out.shape == rgb.shape
    if fmt == "jpeg":
        # lossy (chroma is subsampled), but far nearer than with R and B swapped
        assert np.abs(out.astype(int) - rgb).mean() < 12
        assert np.abs(out.astype(int) - rgb[..., ::-1]).mean() > 40
    else:
        assert np.array_equal(out, rgb)


def test_bad_images_say_what_is_wrong() -> None:
    rgb = np.zeros((48, 64, 3), np.uint8)
    png = encode_image(rgb, "png")
    with pytest.raises(ProtocolError, match="the png is 64×48, the header says 640×480"):
        decode_image(png, "png", 640, 480)
    with pytest.raises(ProtocolError, match="not a readable jpeg"):
        decode_image(png[:50], "jpeg", None, None)
    with pytest.raises(ProtocolError, match="rgb24 of 64×48 has 9216 bytes, this one 9215"):
        decode_image(rgb.tobytes()[:-1], "rgb24", 64, 48)
    with pytest.raises(ProtocolError, match="needs width and height"):
        decode_image(rgb.tobytes(), "rgb24", None, 48)
    with pytest.raises(ProtocolError, match="width 100000 is outside"):
        decode_image(rgb.tobytes(), "rgb24", 100000, 48)


def png_announcing(width: int, height: int) -> bytes:
    """A PNG of one pixel whose header says it is `width` × `height` (its CRC made to fit)."""
    png = bytearray(encode_image(np.zeros((1, 1, 3), np.uint8), "png"))
    png[16:24] = struct.pack(">II", width, height)  # IHDR's data follows the 8-byte signature
    png[29:33] = struct.pack(">I", zlib.crc32(png[12:29]))
    return bytes(png)


def test_images_too_large_are_refused_by_their_header_before_decoding(monkeypatch) -> None:
    def decode(*args):
        raise AssertionError("decoded")

    monkeypatch.setattr(images.cv2, "imdecode", decode)
    for w, h in [(5000, 3750), (4096, 4097), (30000, 22500), (2**31 - 1, 1)]:
        with pytest.raises(ProtocolError, match="more than 4096 pixels a side"):
            decode_image(png_announcing(w, h), "png", None, None)
    with pytest.raises(AssertionError, match="decoded"):  # within the limit it is decoded
        decode_image(png_announcing(4096, 3072), "png", None, None)


UDP_REPLY = protocol.encode_udp(
    Reply(seq=1, x=0, y=0, theta=0, valid=True, markers=1, ms=1, age_ms=1)
)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"seq\r\n3\r\n", "missing field 'x'"),
        (UDP_REPLY.replace(b"markers", b"marker"), "missing field 'markers'"),
        (UDP_REPLY + b"fx\r\n1\r\n", "missing field 'fy'"),
    ],
)
def test_bad_udp_replies_say_what_is_missing(data: bytes, message: str) -> None:
    with pytest.raises(ProtocolError, match=re.escape(message)):
        protocol.decode_udp_reply(data)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"{", "reply is not JSON"),
        (b"\xff", "reply is not JSON"),
        (b"[1]", "not a JSON object"),
        (b'{"seq": 1, "error": 3}', "'error' must be a string"),
        (b'{"seq": "1", "error": "x"}', "'seq' must be an integer"),
        (
            b'{"seq": 1, "x": 0, "y": 0, "theta": 0, "valid": true, "markers": 1, "ms": 1}',
            "'age_ms' must be a number",
        ),
        (
            b'{"seq": 1, "x": 0, "y": 0, "theta": "0", "valid": true, "markers": 1, "ms": 1, '
            b'"age_ms": 1}',
            "'theta' must be a number",
        ),
        (
            b'{"seq": 1, "x": 0, "y": 0, "theta": 0, "valid": 1, "markers": 1, "ms": 1, '
            b'"age_ms": 1}',
            "'valid' must be true or false",
        ),
        (
            b'{"seq": 1, "x": 0, "y": 0, "theta": 0, "valid": true, "markers": 1, "ms": 1, '
            b'"age_ms": 1, "fx": 0}',
            "'fy' must be a number",
        ),
    ],
)
def test_bad_zmq_replies_say_what_is_wrong(data: bytes, message: str) -> None:
    with pytest.raises(ProtocolError, match=re.escape(message)):
        protocol.decode_zmq_reply(data)


def test_the_udp_client_skips_garbage_and_hears_its_server_alone() -> None:
    good = Reply(seq=1, x=0.5, y=-0.25, theta=1.0, valid=True, markers=2, ms=3.0, age_ms=1.0)
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as server,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger,
    ):
        server.bind(("127.0.0.1", 0))
        server.settimeout(5)
        with Client(f"udp://127.0.0.1:{server.getsockname()[1]}", timeout=5) as client:

            def answer() -> None:
                _, address = server.recvfrom(1500)
                forged = Reply(seq=1, x=9.0, y=9.0, theta=0.0, valid=True, markers=9, ms=0,
                               age_ms=0)  # fmt: skip
                stranger.sendto(protocol.encode_udp(forged), address)  # not from the server
                for junk in (b"seq\r\n1\r\n", b"\x00\xff", b"x\r\n"):
                    server.sendto(junk, address)
                server.sendto(protocol.encode_udp(good), address)

            thread = threading.Thread(target=answer)
            thread.start()
            reply = client.query((0.0, 0.0, 0.0))
            thread.join()
    assert reply == good


def test_a_udp_client_with_no_server_times_out() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once closed: nothing listens there
    with (
        Client(f"udp://127.0.0.1:{port}", timeout=0.3) as client,
        pytest.raises(TimeoutError, match="no reply"),
    ):
        client.query((0.0, 0.0, 0.0))


def _job(seq: int, t: float) -> Job:
    return Job(Request(seq=seq), t, UdpPeer("127.0.0.1", seq))


def test_backlog_answers_the_newest_first_and_pushes_out_the_oldest() -> None:
    backlog = Backlog(3)
    assert [backlog.put(_job(i, float(i))) for i in range(3)] == [[], [], []]
    assert [j.request.seq for j in backlog.put(_job(3, 3.0))] == [0]
    assert backlog.take(0).request.seq == 3
    assert [j.request.seq for j in backlog.expire(deadline=2.0)] == [1]
    assert len(backlog) == 1
    assert backlog.take(0).request.seq == 2
    assert backlog.take(0.01) is None


def test_endpoints_default_to_the_loopback_interface() -> None:
    from simtwo_bridge.cli import build_parser

    def endpoints(*argv: str):
        return endpoints_from_args(build_parser().parse_args(["serve", "--model", "m", *argv]))

    ep = endpoints()
    assert (ep.udp, ep.zmq, ep.simtwo_camera, ep.reply_port) == (("127.0.0.1", 9810), None,
                                                                 None, None)  # fmt: skip
    assert endpoints("--zmq").zmq == "tcp://127.0.0.1:5555"
    ep = endpoints("--host", "0.0.0.0", "--zmq", "--udp", "9000", "--reply-port", "9808")
    assert (ep.udp, ep.zmq, ep.reply_port) == (("0.0.0.0", 9000), "tcp://0.0.0.0:5555", 9808)
    assert endpoints("--udp", "10.0.0.2:7").udp == ("10.0.0.2", 7)
    assert endpoints("--udp", "off", "--zmq").udp is None
    with pytest.raises(SystemExit):
        endpoints("--udp", "70000")

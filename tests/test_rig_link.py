"""The rig link's wire protocol (pure: no sockets, no ROS): layout, checks, handshake, key file."""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import struct
from pathlib import Path

import pytest

from test_rig_bridge.rig import RigFault, RigStatus
from test_rig_bridge.rig_link import (
    FRAME_SIZES,
    Body,
    Bye,
    Command,
    CommandFlag,
    Datagram,
    Feedback,
    Hello,
    Interlock,
    KeyFileError,
    Kind,
    Receiver,
    Reject,
    RejectedDatagram,
    Role,
    Sender,
    Welcome,
    decode,
    encode,
    feedback_tuple,
    load_key,
    new_nonce,
    new_session,
    session_id_of,
    write_key,
)

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
CN = bytes(range(0x10, 0x20))
RN = bytes(range(0x20, 0x30))
SID = 0x3C5CF8C8E8A2C3D3  # session_id_of(KEY, CN, RN), the vector of docs/rig_link.md

CMD = Command(
    tick=1234,
    z_set_m=0.0125,
    dz_set_mps=-0.5,
    delta_f_act_n=150.0,
    a_l_m2=0.0314,
    command_age_ticks=0,
    flags=CommandFlag.ENABLE,
)
FB = Feedback(
    tick=1234,
    echo_seq=7,
    echo_t_send_ns=1_000_000_000,
    z_meas_m=0.012,
    f_meas_n=2_500.5,
    f_static_n=2_452.5,
    status=RigStatus.SAFE_RAMP,
    fault=RigFault.FORCE_LIMIT,
    interlock=Interlock.FORCE_LIMIT | Interlock.ESTOP_LATCHED,
)
# The COMMAND test vector of docs/rig_link.md: KEY, session SID, seq 7, t_sender_ns 1e9, CMD.
VECTOR_HEX = (
    "4153524c01030000d3c3a2e8c8f85c3c"
    "070000000000000000ca9a3b00000000"
    "d2040000000000009a9999999999893f"
    "000000000000e0bf0000000000c06240"
    "3255302aa913a03f0000000001000000"
    "627fa79beda67e4b8c46068e54be5350"
    "418dfa5c456eba5b0457e4545587aa57"
)

# The FEEDBACK test vector of docs/rig_link.md: KEY, session SID, seq 3, t_sender_ns 5e6, FB.
FEEDBACK_VECTOR_HEX = (
    "4153524c01040000d3c3a2e8c8f85c3c"
    "0300000000000000404b4c0000000000"
    "d2040000000000000700000000000000"
    "00ca9a3b00000000fa7e6abc7493883f"
    "000000000089a340000000000029a340"
    "02020c0000000000166a7b5337bc3ada"
    "10dcdad2644e86b198bf2d3a755f706f"
    "779b2905f0502ea8"
)


def _mac(key: bytes, msg: bytes) -> bytes:
    return hmac.new(key, msg, hashlib.sha256).digest()


def _remac(frame: bytes | bytearray, key: bytes = KEY) -> bytes:
    """A frame with its trailer recomputed: only the non-HMAC checks can fail."""
    return bytes(frame[:-32]) + _mac(key, bytes(frame[:-32]))


def _rig(session_id: int | None = SID) -> Receiver:
    return Receiver(KEY, Role.RIG, session_id)


def _client(session_id: int | None = SID) -> Receiver:
    return Receiver(KEY, Role.CLIENT, session_id)


def _only(counts: dict[Reject, int], reason: Reject, n: int = 1) -> None:
    assert counts == {r: (n if r is reason else 0) for r in Reject}


# --- layout ---------------------------------------------------------------------------------


def test_frame_sizes() -> None:
    assert FRAME_SIZES == {
        Kind.HELLO: 80,
        Kind.WELCOME: 96,
        Kind.COMMAND: 112,
        Kind.FEEDBACK: 120,
        Kind.BYE: 64,
    }
    assert all(n % 8 == 0 for n in FRAME_SIZES.values())


@pytest.mark.parametrize(
    ("session_id", "body"),
    [
        (0, Hello(CN)),
        (SID, Welcome(CN, RN)),
        (SID, CMD),
        (SID, FB),
        (SID, Bye()),
    ],
)
def test_round_trip_every_kind(session_id: int, body: Body) -> None:
    frame = encode(KEY, session_id, 42, 123_456_789, body)
    assert len(frame) == FRAME_SIZES[body.KIND]
    d = decode(KEY, frame)
    assert d == Datagram(body.KIND, 0, session_id, 42, 123_456_789, body)


def test_command_layout_matches_hand_packed_bytes() -> None:
    frame = encode(KEY, SID, 7, 1_000_000_000, CMD)
    expected = bytearray(80)
    expected[0:4] = b"ASRL"
    expected[4] = 1  # version
    expected[5] = 3  # kind COMMAND
    struct.pack_into("<H", expected, 6, 0)  # flags
    struct.pack_into("<Q", expected, 8, SID)
    struct.pack_into("<Q", expected, 16, 7)  # seq
    struct.pack_into("<Q", expected, 24, 1_000_000_000)  # t_sender_ns
    struct.pack_into("<Q", expected, 32, 1234)  # tick
    struct.pack_into("<d", expected, 40, 0.0125)  # z_set_m
    struct.pack_into("<d", expected, 48, -0.5)  # dz_set_mps
    struct.pack_into("<d", expected, 56, 150.0)  # delta_f_act_n
    struct.pack_into("<d", expected, 64, 0.0314)  # a_l_m2
    struct.pack_into("<I", expected, 72, 0)  # command_age_ticks
    struct.pack_into("<I", expected, 76, 1)  # flags: enable
    assert frame[:80] == bytes(expected)
    assert frame[80:] == _mac(KEY, bytes(expected))
    assert frame.hex() == VECTOR_HEX


def test_feedback_layout_offsets() -> None:
    frame = encode(KEY, SID, 3, 99, FB)
    assert struct.unpack_from("<QQQddd", frame, 32) == (
        1234,
        7,
        1_000_000_000,
        0.012,
        2_500.5,
        2_452.5,
    )
    assert frame[80] == 2  # status SAFE_RAMP
    assert frame[81] == 2  # fault FORCE_LIMIT
    assert struct.unpack_from("<H", frame, 82) == (0b1100,)  # interlock force limit, estop
    assert frame[84:88] == bytes(4)  # reserved
    assert frame[88:] == _mac(KEY, frame[:88])
    assert encode(KEY, SID, 3, 5_000_000, FB).hex() == FEEDBACK_VECTOR_HEX


def test_session_id_derivation() -> None:
    digest = _mac(KEY, b"session" + CN + RN)
    assert session_id_of(KEY, CN, RN) == int.from_bytes(digest[:8], "little") == SID
    assert session_id_of(KEY, RN, CN) != SID
    assert session_id_of(OTHER_KEY, CN, RN) != SID


# --- checks ---------------------------------------------------------------------------------


def test_decode_raises_rejected_datagram_with_reason() -> None:
    with pytest.raises(RejectedDatagram) as info:
        decode(KEY, b"ASRL")
    assert info.value.reason is Reject.LENGTH
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"ASRL\x01\x03",  # shorter than a header
        encode(KEY, SID, 1, 0, CMD)[:-1],  # truncated
        encode(KEY, SID, 1, 0, CMD) + b"\x00",  # oversized
        encode(KEY, SID, 1, 0, Bye()) + bytes(100),  # longer than any frame
        _remac(encode(KEY, SID, 1, 0, CMD)[:80] + bytes(8)),  # right MAC, wrong size for COMMAND
    ],
)
def test_length_rejected(data: bytes) -> None:
    rx = _rig()
    assert rx.accept(data) is None
    _only(rx.counts, Reject.LENGTH)


def test_magic_version_kind_rejected() -> None:
    frame = bytearray(encode(KEY, SID, 1, 0, CMD))
    cases = {
        Reject.MAGIC: _remac(b"ASRX" + frame[4:]),
        Reject.VERSION: _remac(frame[:4] + b"\x02" + frame[5:]),
        Reject.KIND: _remac(frame[:5] + b"\x09" + frame[6:]),  # unknown kind, 112 bytes
    }
    for reason, data in cases.items():
        rx = _rig()
        assert rx.accept(data) is None
        _only(rx.counts, reason)
        with pytest.raises(RejectedDatagram) as info:
            decode(KEY, data)
        assert info.value.reason is reason


def test_kind_travelling_the_wrong_way_rejected() -> None:
    client, rig = _client(), _rig()
    assert client.accept(encode(KEY, SID, 1, 0, CMD)) is None  # a reflected COMMAND
    assert rig.accept(encode(KEY, SID, 1, 0, FB)) is None
    _only(client.counts, Reject.KIND)
    _only(rig.counts, Reject.KIND)
    assert client.last_seq == rig.last_seq == 0


def test_every_flipped_bit_after_magic_version_kind_is_an_hmac_reject() -> None:
    frame = encode(KEY, SID, 5, 77, CMD)
    rx = _rig()
    n = 0
    for i in range(6, len(frame)):  # flags, session, seq, time, body, HMAC
        for bit in range(8):
            bad = bytearray(frame)
            bad[i] ^= 1 << bit
            assert rx.accept(bytes(bad)) is None, (i, bit)
            n += 1
    _only(rx.counts, Reject.HMAC, n)
    assert rx.accepted == 0
    assert rx.accept(frame) is not None


def test_wrong_key_is_an_hmac_reject() -> None:
    rx = _rig()
    assert rx.accept(encode(OTHER_KEY, SID, 1, 0, CMD)) is None
    _only(rx.counts, Reject.HMAC)


def test_undefined_status_is_a_field_reject() -> None:
    frame = bytearray(encode(KEY, SID, 1, 0, FB))
    frame[80] = 9
    rx = _client()
    assert rx.accept(_remac(frame)) is None
    _only(rx.counts, Reject.FIELD)


def test_other_session_rejected() -> None:
    rx = _rig()
    assert rx.accept(encode(KEY, SID + 1, 1, 0, CMD)) is None
    _only(rx.counts, Reject.SESSION)
    no_session = _rig(None)
    assert no_session.accept(encode(KEY, SID, 1, 0, CMD)) is None
    _only(no_session.counts, Reject.SESSION)


def test_hello_is_exempt_from_the_session_check_but_needs_session_zero() -> None:
    rx = _rig()
    for seq in (1, 1, 1):  # exempt from SEQUENCE as well: a retry may repeat it
        d = rx.accept(encode(KEY, 0, seq, 0, Hello(CN)))
        assert d is not None
        assert d.body == Hello(CN)
    assert rx.session_id == SID
    frame = bytearray(encode(KEY, 0, 1, 0, Hello(CN)))
    struct.pack_into("<Q", frame, 8, SID)
    assert rx.accept(_remac(frame)) is None
    _only(rx.counts, Reject.SESSION)


@pytest.mark.parametrize("seq", [5, 4, 1])
def test_replayed_duplicate_or_older_seq_rejected(seq: int) -> None:
    rx = _rig()
    assert rx.accept(encode(KEY, SID, 5, 0, CMD)) is not None
    assert rx.accept(encode(KEY, SID, seq, 0, CMD)) is None
    _only(rx.counts, Reject.SEQUENCE)
    assert rx.last_seq == 5
    assert rx.accept(encode(KEY, SID, 6, 0, CMD)) is not None  # a gap is fine (loss)
    assert rx.accept(encode(KEY, SID, 9, 0, CMD)) is not None
    assert rx.accepted == 3


def test_rejects_are_counted_per_reason_and_change_no_state() -> None:
    rx = _rig()
    good = encode(KEY, SID, 3, 0, CMD)
    assert rx.accept(good) is not None
    rx.accept(good)  # duplicate
    rx.accept(good[:-2])
    rx.accept(encode(OTHER_KEY, SID, 10, 0, CMD))
    rx.accept(encode(OTHER_KEY, SID, 11, 0, CMD))
    rx.accept(encode(KEY, SID + 1, 12, 0, CMD))
    expected = dict.fromkeys(Reject, 0)
    expected.update({Reject.SEQUENCE: 1, Reject.LENGTH: 1, Reject.HMAC: 2, Reject.SESSION: 1})
    assert rx.counts == expected
    assert rx.accepted == 1
    assert rx.last_seq == 3
    assert rx.session_id == SID
    assert rx.last_reject is not None
    assert rx.last_reject.reason is Reject.SESSION


def test_bye_ends_the_session() -> None:
    rx = _rig()
    d = rx.accept(encode(KEY, SID, 1, 0, Bye()))
    assert d is not None
    assert d.kind is Kind.BYE
    assert rx.session_id is None
    assert rx.accept(encode(KEY, SID, 2, 0, CMD)) is None
    _only(rx.counts, Reject.SESSION)


# --- handshake ------------------------------------------------------------------------------


def test_handshake_opens_the_same_session_on_both_ends() -> None:
    client_tx, client_rx = Sender(KEY), _client(None)
    rig_tx, rig_rx = Sender(KEY), _rig(None)
    nonce = new_nonce()
    assert len(nonce) == 16
    assert nonce != new_nonce()
    client_rx.expect_welcome(nonce)
    hello = rig_rx.accept(client_tx.pack(Hello(nonce), 10))
    assert hello is not None
    assert isinstance(hello.body, Hello)
    welcome, sid = new_session(KEY, hello.body.client_nonce)
    assert sid == session_id_of(KEY, nonce, welcome.rig_nonce) != 0
    rig_rx.session_id = rig_tx.session_id = sid
    w = client_rx.accept(rig_tx.pack(welcome, 20))
    assert w is not None
    assert client_rx.session_id == sid
    assert client_rx.last_seq == 1
    client_tx.session_id = sid
    cmd = rig_rx.accept(client_tx.pack(CMD, 30))
    assert cmd is not None
    assert (cmd.session_id, cmd.seq) == (sid, 1)
    fb = client_rx.accept(rig_tx.pack(FB, 40))
    assert fb is not None
    assert fb.seq == 2
    assert client_rx.counts == rig_rx.counts == dict.fromkeys(Reject, 0)


def test_replayed_welcome_refused() -> None:
    old = encode(KEY, SID, 1, 0, Welcome(CN, RN))  # answered an earlier HELLO (nonce CN)
    rx = _client(None)
    rx.expect_welcome(bytes(16))  # this HELLO's nonce
    assert rx.accept(old) is None
    _only(rx.counts, Reject.SESSION)
    assert rx.session_id is None
    # echoes our nonce but carries a session id that is not derived from the nonces
    rx.expect_welcome(CN)
    assert rx.accept(encode(KEY, SID + 1, 1, 0, Welcome(CN, RN))) is None
    _only(rx.counts, Reject.SESSION, 2)
    # carries the id derived from our nonce but echoes another one
    ours = bytes(range(16))
    rx.expect_welcome(ours)
    assert rx.accept(encode(KEY, session_id_of(KEY, ours, RN), 1, 0, Welcome(CN, RN))) is None
    _only(rx.counts, Reject.SESSION, 3)
    rx.expect_welcome(CN)
    # a WELCOME nobody asked for
    idle = _client(None)
    assert idle.accept(old) is None
    _only(idle.counts, Reject.SESSION)
    # the genuine answer, once; its replay is then refused as well
    assert rx.accept(old) is not None
    assert rx.session_id == SID
    assert rx.accept(old) is None
    _only(rx.counts, Reject.SESSION, 4)


def test_expect_welcome_is_client_only() -> None:
    with pytest.raises(ValueError, match="client"):
        _rig().expect_welcome(CN)


def test_sender_numbers_from_one_per_session() -> None:
    tx = Sender(KEY)
    with pytest.raises(ValueError, match="no session"):
        tx.pack(CMD, 0)
    h1, h2 = tx.pack(Hello(CN), 0), tx.pack(Hello(CN), 1)
    assert [(decode(KEY, h).session_id, decode(KEY, h).seq) for h in (h1, h2)] == [(0, 1), (0, 2)]
    tx.session_id = SID
    assert [decode(KEY, tx.pack(CMD, t)).seq for t in range(3)] == [1, 2, 3]
    tx.session_id = SID + 1
    assert decode(KEY, tx.pack(Bye(), 0)).seq == 1


def test_encode_refuses_invalid_fields() -> None:
    with pytest.raises(ValueError, match="seq"):
        encode(KEY, SID, 0, 0, CMD)
    with pytest.raises(ValueError, match="HELLO"):
        encode(KEY, SID, 1, 0, Hello(CN))
    with pytest.raises(ValueError, match="HELLO"):
        encode(KEY, 0, 1, 0, CMD)
    with pytest.raises(ValueError, match="key"):
        encode(KEY[:16], SID, 1, 0, CMD)
    with pytest.raises(ValueError, match="t_sender_ns"):
        encode(KEY, SID, 1, -1, CMD)
    with pytest.raises(ValueError, match="client_nonce"):
        Hello(CN[:15])
    with pytest.raises(ValueError, match="command_age_ticks"):
        Command(0, 0.0, 0.0, 0.0, 0.0, 2**32, CommandFlag.NONE)


def test_reserved_bits_are_ignored_on_receipt() -> None:
    frame = bytearray(encode(KEY, SID, 1, 0, CMD))
    struct.pack_into("<I", frame, 76, 0xFFFF_FFF1)  # enable + reserved bits
    d = decode(KEY, _remac(frame))
    assert isinstance(d.body, Command)
    assert d.body.flags == CommandFlag.ENABLE


# --- key file -------------------------------------------------------------------------------


def _key_file(tmp_path: Path, text: str, mode: int) -> Path:
    p = tmp_path / "rig_link.key"
    p.write_text(text)
    p.chmod(mode)
    return p


def test_private_key_file_accepted(tmp_path: Path) -> None:
    p = _key_file(tmp_path, "  " + KEY.hex().upper() + "\n\n", 0o600)
    assert load_key(p) == KEY
    p.chmod(0o400)
    assert load_key(str(p)) == KEY


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o620, 0o602])
def test_shared_key_file_refused_naming_the_mode(tmp_path: Path, mode: int) -> None:
    p = _key_file(tmp_path, KEY.hex(), mode)
    with pytest.raises(KeyFileError, match=f"mode {mode:04o}") as info:
        load_key(p)
    assert isinstance(info.value, PermissionError)
    assert str(p) in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        "",
        KEY.hex()[:-1],
        KEY.hex() + "0",
        KEY.hex()[:-1] + "g",
        KEY.hex()[:32] + " " + KEY.hex()[32:],  # whitespace only around the key
        "0x" + KEY.hex()[2:],
    ],
)
def test_malformed_key_file_refused(tmp_path: Path, text: str) -> None:
    p = _key_file(tmp_path, text, 0o600)
    with pytest.raises(KeyFileError, match="64 hex characters"):
        load_key(p)


def test_missing_key_file_refused(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="does not exist"):
        load_key(tmp_path / "nope.key")
    with pytest.raises(KeyFileError, match="not a regular file"):
        load_key(tmp_path)


def test_write_key_creates_a_private_file(tmp_path: Path) -> None:
    p = tmp_path / "new.key"
    old_umask = os.umask(0o000)  # even with a permissive umask
    try:
        key = write_key(p)
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o600
    assert len(key) == 32
    assert load_key(p) == key
    assert write_key(tmp_path / "other.key") != key


def test_write_key_refuses_to_overwrite(tmp_path: Path) -> None:
    p = _key_file(tmp_path, "precious\n", 0o644)
    with pytest.raises(KeyFileError, match="refusing to overwrite"):
        write_key(p)
    assert p.read_text() == "precious\n"
    assert stat.S_IMODE(p.stat().st_mode) == 0o644
    link = tmp_path / "link.key"
    link.symlink_to(tmp_path / "dangling")
    with pytest.raises(KeyFileError, match="refusing to overwrite"):
        write_key(link)
    assert not (tmp_path / "dangling").exists()


# --- the real-time fast paths (issue 34) ----------------------------------------------------


def test_pack_command_is_the_vector_and_packs_as_pack_does() -> None:
    """Sender.pack_command gives the bytes of Sender.pack(Command(...)): the vector of
    docs/rig_link.md, and a run of commands with every flag."""
    s = Sender(KEY)
    s.resume(SID, 7)
    got = s.pack_command(1234, 0.0125, -0.5, 150.0, 0.0314, 0, 1, 1_000_000_000)
    assert got.hex() == "".join(VECTOR_HEX)
    fast, slow = Sender(KEY, SID), Sender(KEY, SID)
    for k, flags in enumerate((1, 3, 9, 11, 15)):
        cmd = Command(k, 0.01 * k, -0.1, float(k), 0.03, k * 7, CommandFlag(flags))
        assert fast.pack_command(k, 0.01 * k, -0.1, float(k), 0.03, k * 7, flags, 5 + k) == (
            slow.pack(cmd, 5 + k)
        )
    with pytest.raises(ValueError, match="out of range"):
        fast.pack_command(-1, 0.0, 0.0, 0.0, 0.0, 0, 1, 0)
    with pytest.raises(ValueError, match="no session"):
        Sender(KEY).pack_command(1, 0.0, 0.0, 0.0, 0.0, 0, 1, 0)


def _bad_feedbacks() -> list[bytes]:
    """One FEEDBACK of session SID, seq 3, and every kind of damage to it."""
    good = bytes.fromhex("".join(FEEDBACK_VECTOR_HEX))
    out = [good]
    flipped = bytearray(good)
    flipped[40] ^= 1
    out.append(bytes(flipped))  # HMAC
    out.append(good[:-1])  # LENGTH
    out.append(b"XSRL" + good[4:])  # MAGIC
    out.append(_remac(good[:4] + b"\x02" + good[5:]))  # VERSION
    other = bytearray(good)
    other[8:16] = struct.pack("<Q", SID + 1)
    out.append(_remac(other))  # SESSION
    field = bytearray(good)
    field[32 + 48] = 9  # status 9
    out.append(_remac(field))  # FIELD
    out.append(encode(KEY, SID, 3, 1, FB))  # SEQUENCE, once the good one is in
    out.append(encode(KEY, SID, 2, 1, FB))  # SEQUENCE: older
    out.append(encode(KEY, SID, 4, 1, Welcome(CN, RN)))  # another kind: the slow path
    out.append(encode(OTHER_KEY, SID, 5, 1, FB))  # HMAC: another key
    out.append(encode(KEY, SID, 6, 9, FB))  # good again, newer
    return out


def test_accept_feedback_accepts_and_rejects_exactly_as_accept() -> None:
    """The fast path and Receiver.accept side by side on the same datagrams, in order: the
    same datagrams accepted (the same fields), the same reasons counted, the same state."""
    fast, slow = _client(), _client()
    for data in _bad_feedbacks():
        a, b = fast.accept_feedback(data), slow.accept(data)
        if b is None:
            assert a is None
        elif isinstance(b.body, Feedback):
            f = b.body
            want = (f.tick, f.echo_seq, f.echo_t_send_ns, f.z_meas_m, f.f_meas_n, f.f_static_n)
            want += (int(f.status), int(f.fault), int(f.interlock))
            assert a == want == feedback_tuple(f)
        else:
            assert isinstance(a, Datagram) and a == b
        assert fast.counts == slow.counts and fast.last_seq == slow.last_seq
        assert fast.accepted == slow.accepted
    assert slow.accepted == 2 and sum(slow.counts.values()) == 10


def test_phase_lock_moves_the_send_time_so_the_rig_steps_mid_period() -> None:
    """A rig that steps 80 us after each command arrives (the worst phase: any jitter moves a
    command past the step): one move of the send time by -420 us (= +580 modulo 1 ms) puts the
    step at 500 us; a rig already mid-period is left alone; a drift out of the tolerance is
    followed."""
    from test_rig_bridge.remote import PhaseLock

    lock = PhaseLock(1_000_000, window=50)
    for _ in range(49):
        lock.add(80_000)
    assert lock.take_shift() == 0
    lock.add(80_000)
    assert lock.median_ns == 80_000 and lock.take_shift() == 580_000
    assert lock.take_shift() == 0  # taken once
    for rtt in [500_000 + 10_000 * (i % 5) for i in range(200)]:
        lock.add(rtt)
    assert lock.take_shift() == 0 and len(lock.shifts) == 1
    for _ in range(50):
        lock.add(780_000)  # the rig's clock drifted by 260 us
    assert lock.take_shift() == 280_000


def test_phase_lock_holds_the_bridges_target_round_trip() -> None:
    """The bridge's target (rig_phase_target_us, 700 us) and tolerance (100 us): a rig found at
    500 us is moved by +800 us modulo 1 ms (the send 200 us earlier, the step 200 us later
    after it); one at 650 us is inside the tolerance; a target outside the period is refused."""
    from test_rig_bridge.remote import PhaseLock

    lock = PhaseLock(1_000_000, window=20, tolerance_ns=100_000, target_ns=700_000)
    for _ in range(20):
        lock.add(500_000)
    assert lock.take_shift() == 800_000
    for _ in range(20):
        lock.add(650_000)
    assert lock.take_shift() == 0 and lock.median_ns == 650_000
    with pytest.raises(ValueError, match="not inside the period"):
        PhaseLock(1_000_000, target_ns=1_000_000)


def test_release_in_window_takes_the_nearest_point_on_the_periods_circle() -> None:
    from test_rig_bridge.remote import release_in_window

    dt = 1_000_000
    assert release_in_window(600_000, 450_000, 950_000, dt) == 600_000
    assert release_in_window(300_000, 450_000, 950_000, dt) == 450_000
    assert release_in_window(100_000, 450_000, 950_000, dt) == 950_000  # 150 us across 0
    assert release_in_window(960_000, 450_000, 950_000, dt) == 950_000


def test_real_time_feedback_is_looked_up_by_the_tick_a_sample_is_owed() -> None:
    """RemoteRig in real time: each FEEDBACK kept by its tick; a sample gets the one it is owed,
    else the newest older one (counted late); the rig's newer answer to the same command (it
    stepped again on it: ours came late, or stopped) replaces the older one, so a safe stop
    shows; an older tick than the newest is a duplicate, dropped."""
    from test_rig_bridge.remote import RemoteRig

    rig = RemoteRig(KEY, ("127.0.0.1", 9), realtime=True)
    try:

        def fb(
            tick: int, status: int = 0
        ) -> tuple[int, int, int, float, float, float, int, int, int]:
            return (
                tick,
                tick,
                0,
                0.001 * tick,
                2000.0 + tick,
                2452.5,
                status,
                3 if status else 0,
                0,
            )

        for k in (1, 2, 3):
            rig._keep(fb(k), 0)
        assert rig.owed(2) == fb(2) and rig.stats.late == 0
        assert rig.owed(5) == fb(3) and rig.stats.late == 1  # not come: the newest older one
        rig._keep(fb(3, status=1), 0)  # the rig stepped again on command 3: SAFE_HOLD
        assert rig.owed(4)[6] == 1 and rig.stats.duplicates == 1
        rig._keep(fb(2), 0)  # older than the newest: dropped
        assert rig.owed(2) == fb(2) and rig.newest_tick == 3
        assert RemoteRig(KEY, ("127.0.0.1", 9), realtime=True).owed(0) is None
    finally:
        rig.sock.close()


def test_a_duplicate_says_whose_lateness_it_was() -> None:
    """The rig stepped again on command k. Its answer back within a period of k's send: the
    rig's step before had already taken k (it stepped late, after k came); a period or more:
    our k + 1 reached the rig after its step (sent late, or the path)."""
    from test_rig_bridge.remote import PERIOD_NS, RemoteRig

    rig = RemoteRig(KEY, ("127.0.0.1", 9), realtime=True)
    try:
        sent = 5_000_000

        def fb(tick: int) -> tuple[int, int, int, float, float, float, int, int, int]:
            return (tick, tick, sent, 0.0, 2000.0, 2452.5, 0, 0, 0)

        rig._keep(fb(1), sent + 100_000)  # the rig's late step took command 1 early
        rig._keep(fb(1), sent + 700_000)  # its on-time step: the same command again
        rig._keep(fb(1), sent + PERIOD_NS + 700_000)  # the step after: command 2 missed it
        s = rig.stats
        assert (s.duplicates, s.duplicates_rig_late, s.duplicates_command_late) == (2, 1, 1)
        v = s.values(rig.receiver)
        assert v["link_duplicates_rig_late"] == 1 and v["link_duplicates_command_late"] == 1
    finally:
        rig.sock.close()


def test_the_rig_server_runs_above_the_graph_in_real_time() -> None:
    from hil_tools.run.rig_server import rig_rt_priority

    assert rig_rt_priority(20, "realtime") == 21
    assert rig_rt_priority(20, "lockstep") == 20
    assert rig_rt_priority(0, "realtime") == 0
    assert rig_rt_priority(98, "realtime") == 98

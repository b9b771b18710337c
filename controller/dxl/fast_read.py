"""Judging reads from their bytes (pure functions; the driver, :mod:`controller.dxl`,
sends the reads): a fast read that failed, whose part came, whose did not, whose came
damaged. (The whole status packets among a read's bytes, which tell a late reply to an
earlier request from the read's own, are each protocol's:
:meth:`controller.dxl.protocol.Protocol.status_packets`.)

A Fast Sync Read / Fast Bulk Read status packet (Protocol 2.0, e-manual "Fast Sync Read
(0x8A)") is one header (``FF FF FD 00``, ID ``FE``, length, instruction ``55``: 8 bytes)
and then one part a listed servo, in request order: error, ID, data, CRC, where each part's
CRC is the running CRC of the packet so far and the last one is the packet's CRC. The
header travels with the first part sent.
"""

from __future__ import annotations

from collections.abc import Sequence

from dynamixel.protocol2 import crc16

FAST_HEADER = (0xFF, 0xFF, 0xFD, 0x00, 0xFE)
"""Header, reserved byte and ID 0xFE of a fast status packet; then length (2), INST."""
FAST_PARTS_AT = 8
"""Where the first part starts: after header 4, ID, length 2, instruction."""


def fast_outcomes(
    names: Sequence[str], ids: Sequence[int], received: bytes, part: int
) -> dict[str, str]:
    """What became of each servo's part of a fast read that failed, from the bytes.

    ``received``: every byte of the read; ``part``: one part's size (error, ID, data, CRC).
    The packet's header travels with the first part sent. A missing part (a servo that did
    not answer, a dropped part) leaves the read short: the parts that came are counted
    from the bytes past the header, their ID bytes say whose, and the others are
    ``no_reply``; a part that came with no ID of this read is ``corrupt``. All parts there
    (every byte, a part with a damaged ID byte too) and the packet still bad: the damaged
    parts are those whose running CRC fails (each part's CRC covers the packet so far,
    e-manual "Fast Sync Read"). Exact for any number
    of damaged parts, or of missing ones; where one read has both, a damaged part with its
    ID intact counts as answered.
    """
    k = len(names)
    # The header came if its bytes are there, or (damaged) if the byte count says so.
    header = received[: len(FAST_HEADER)] == bytes(FAST_HEADER) or (
        len(received) % part == FAST_PARTS_AT % part and len(received) >= FAST_PARTS_AT
    )
    body = received[FAST_PARTS_AT:] if header else received
    came = min(k, round(len(body) / part))
    if received and not came:
        came = 1  # bytes came, too few for a part: one damaged part
    by_id = dict(zip(ids, names, strict=True))
    present: list[str] = []
    for i in range(came):
        o = i * part + 1
        name = by_id.get(body[o]) if o < len(body) else None
        if name is not None and name not in present:
            present.append(name)
    whole = len(received) == FAST_PARTS_AT + k * part
    if header and came == k and (len(present) == k or whole):
        # Every part is here, in request order (a damaged ID byte included): each one's
        # running CRC says whether it is damaged.
        bad = _bad_parts(received, k, part) or {k - 1}
        return {n: "corrupt" if i in bad else "answered" for i, n in enumerate(names)}
    outcomes = dict.fromkeys(present, "answered")
    damaged = came - len(present)  # parts that came with no ID of this read
    rest = [n for n in names if n not in outcomes]
    for j, name in enumerate(rest):
        outcomes[name] = "corrupt" if j < damaged else "no_reply"
    if not header and came == k and not damaged and rest == []:
        outcomes[names[0]] = "corrupt"  # every part came, the header damaged
    return {n: outcomes[n] for n in names}


def _bad_parts(packet: bytes, k: int, part: int) -> set[int]:
    """Indices of the parts whose running CRC does not check.

    Each part's CRC covers the packet so far; the next device goes on from its own CRC
    bytes (its state is then the CRC over them), so each part is checked from the previous
    part's CRC bytes as received, or as they should have been (a damaged CRC byte then
    fails only its own part).
    """
    bad: set[int] = set()
    states = {crc16(packet[:FAST_PARTS_AT])}
    for i in range(k):
        o = FAST_PARTS_AT + i * part
        body, tail = packet[o : o + part - 2], packet[o + part - 2 : o + part]
        if len(tail) < 2:
            bad.add(i)
            break
        got = tail[0] | tail[1] << 8
        expected = {crc16(body, state) for state in states}
        if got not in expected:
            bad.add(i)
        states = {crc16(tail, got)} | {crc16(bytes([e & 0xFF, e >> 8]), e) for e in expected}
    return bad

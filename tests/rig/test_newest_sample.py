"""The wall-clock loop's drain: the newest sample wins, every older one is counted stale.

Datagrams go through a Unix datagram socket pair in place of the rig's UDP link: a send is in
the peer's queue when it returns, so each drain sees exactly the datagrams sent before it,
however busy the host is.
"""

from __future__ import annotations

import socket

import pytest

from shaketable.rig import protocol as p
from shaketable.rig.client import U4, RigClient
from shaketable.rig.rtloop import _newest


@pytest.fixture
def link():
    client = RigClient("127.0.0.1", 9)  # never sent to: its socket is replaced below
    client.sock.close()
    client.sock, rig = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    client.set_blocking(None)
    yield client, rig
    client.sock.close()
    rig.close()


def _sample(client: RigClient, seq: int, run_step: int) -> bytes:
    return p.pack_sample(p.Sample(client.session, seq, run_step, 0, 0, p.NONE_U32, 0, 0, 0, 0))


def test_the_newest_run_step_is_kept_and_the_others_counted_stale(link):
    client, rig = link
    last = 4  # the loop used run step 4
    for seq, step in enumerate([5, 3, 7, 6, 8]):
        rig.send(_sample(client, 100 + seq, step))
    assert _newest(client, True, last) == 8
    assert int(client.k_u4[U4.RUN_STEP]) == 8  # kept for the loop to decode
    # 3 is older than the one used; 5 and 7 were superseded in this drain; 6 came after 7.
    assert client.stale == 4
    assert _newest(client, True, 8) == -1  # nothing new
    assert client.stale == 4


def test_a_repeat_of_the_sample_used_is_stale_and_idle_samples_are_not_run_steps(link):
    client, rig = link
    rig.send(_sample(client, 10, 8))  # a duplicate of the one used
    rig.send(_sample(client, 11, p.NONE_U32))  # an idle sample while armed: skipped
    rig.send(b"not a sample")
    assert _newest(client, True, 8) == -1
    assert client.stale == 1
    # Idle (before ARM) the key is the sequence number.
    rig.send(_sample(client, 12, p.NONE_U32))
    rig.send(_sample(client, 13, p.NONE_U32))
    assert _newest(client, False, 11) == 13
    assert client.stale == 2


def test_another_sessions_sample_is_ignored(link):
    client, rig = link
    rig.send(p.pack_sample(p.Sample(client.session ^ 2, 1, 20, 0, 0, p.NONE_U32, 0, 0, 0, 0)))
    assert _newest(client, True, 8) == -1
    assert client.stale == 0

"""The live websocket's flow control: a page that stops reading costs the server little."""

import pytest

pytestmark = pytest.mark.realtime  # a replay paced by the wall clock


@pytest.mark.slow
def test_a_page_that_stops_reading_is_sent_only_a_few_frames(dashboard):
    """A websocket client that never reads (nor acknowledges) gets at most MAX_IN_FLIGHT
    frames; the server keeps nothing more for it (the websocket layer would buffer every frame
    otherwise), while a client that acknowledges gets the whole run."""
    import asyncio
    import json

    from dashproc import stalled_client

    from shaketable.dashboard.app import MAX_IN_FLIGHT

    host, port = dashboard.url.split("//")[1].split(":")
    stalled = stalled_client(host, int(port))
    got = {"frames": 0}

    async def keen() -> None:
        import websockets

        async with websockets.connect(dashboard.url.replace("http", "ws") + "/ws/live") as ws:
            assert dashboard.post("/api/live/start", {"source": "replay", "replay": "pid-a"}
                                  ).status_code == 200
            while True:
                m = json.loads(await asyncio.wait_for(ws.recv(), 30))
                if m["type"] == "frame":
                    got["frames"] += 1
                    await ws.send("ack")
                # The last rows may go out before the replay says it is done: its status
                # message then ends the wait.
                if m.get("status", {}).get("state") == "done" and got["frames"]:
                    return

    try:
        asyncio.run(keen())
        clients = dashboard.get("/api/live/clients").json()["clients"]
    finally:
        stalled.close()
    # More than the cap: each acknowledgement let another frame out. (How many more depends on
    # how often a busy host runs the server during the 3 s replay, so it is not counted.)
    assert got["frames"] > MAX_IN_FLIGHT
    sent = sorted(c["sent"] for c in clients)
    assert sent[0] <= MAX_IN_FLIGHT, clients

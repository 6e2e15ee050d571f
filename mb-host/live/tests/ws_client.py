"""A Foxglove WebSocket client for the live tests: offers foxglove.websocket.v1 and its
successor foxglove.sdk.v1 (the one the foxglove SDK server speaks; same messages).

  ws_client.py URL QUIET_SECONDS

Connects, subscribes to every advertised channel (also ones advertised later), and collects
messages until none has arrived for QUIET_SECONDS. Prints {topic: [[log_time, payload], ...]}
as JSON (payloads of json channels parsed, others base64). Exit status 3: `websockets` missing.
"""

import asyncio
import base64
import json
import struct
import sys

try:
    import websockets
except ImportError:
    print("missing python modules: websockets", file=sys.stderr)
    sys.exit(3)


async def collect(url, quiet):
    received = {}
    channels = {}
    subscriptions = {}
    next_id = 1
    async with websockets.connect(url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"], max_size=None) as ws:
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=quiet)
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        subscriptions[next_id] = ch["id"]
                        subs.append({"id": next_id, "channelId": ch["id"]})
                        next_id += 1
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            if frame[0] != 0x01:
                continue
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            payload = frame[13:]
            ch = channels[subscriptions[sub_id]]
            if ch["encoding"] == "json":
                value = json.loads(payload)
            else:
                value = base64.b64encode(payload).decode("ascii")
            received.setdefault(ch["topic"], []).append([log_time, value])
    return received


def main(url, quiet):
    print(json.dumps(asyncio.run(collect(url, float(quiet)))))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

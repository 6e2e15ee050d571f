"""python-can as the independent reader of CAN log files, for tests/python_can.rs.

    can_oracle.py read FORMAT PATH   frames as python-can reads them, one JSON list
    can_oracle.py fetch DEST         python-can's own sample logs (the sdist's test/data,
                                     fetched with pip) into DEST/data

Exit status 3: python-can (or pip's download) is not available.
"""

import json
import os
import sys
import time


def fail_unavailable(why):
    print(why, file=sys.stderr)
    sys.exit(3)


def read(fmt, path):
    os.environ["TZ"] = "UTC"  # ASC dates carry no zone; the project writes and reads UTC.
    time.tzset()
    try:
        import can
    except ImportError as e:
        fail_unavailable(f"python-can: {e}")
    readers = {
        "asc": lambda: can.ASCReader(path, relative_timestamp=False),
        "blf": lambda: can.BLFReader(path),
        "trc": lambda: can.TRCReader(path),
        "candump": lambda: can.CanutilsLogReader(path),
    }
    out = []
    for m in readers[fmt]():
        out.append(
            {
                "t": repr(float(m.timestamp)),
                "id": m.arbitration_id,
                "ext": m.is_extended_id,
                "rtr": m.is_remote_frame,
                "err": m.is_error_frame,
                "fd": m.is_fd,
                "brs": m.bitrate_switch,
                "esi": m.error_state_indicator,
                "dlc": m.dlc,
                "data": bytes(m.data or b"").hex(),
                "rx": m.is_rx,
                "channel": m.channel if isinstance(m.channel, (int, str)) else None,
            }
        )
    json.dump(out, sys.stdout)


def fetch(dest):
    import importlib.metadata
    import subprocess
    import tarfile

    data = os.path.join(dest, "data")
    if os.path.isdir(data):
        print(data)
        return
    try:
        version = importlib.metadata.version("python-can")
    except importlib.metadata.PackageNotFoundError:
        fail_unavailable("python-can is not installed")
    sdist = os.path.join(dest, "sdist")
    got = subprocess.run(
        [sys.executable, "-m", "pip", "download", "-q", "--no-binary", ":all:",
         "--no-deps", f"python-can=={version}", "-d", sdist],
        capture_output=True, text=True,
    )
    if got.returncode != 0:
        fail_unavailable(f"pip download python-can=={version}: {got.stderr.strip()}")
    archive = next(f for f in os.listdir(sdist) if f.endswith(".tar.gz"))
    tmp = data + ".partial"
    os.makedirs(tmp, exist_ok=True)
    with tarfile.open(os.path.join(sdist, archive)) as tar:
        for member in tar.getmembers():
            parts = member.name.split("/")
            if len(parts) == 4 and parts[1:3] == ["test", "data"] and member.isfile():
                member.name = parts[3]
                tar.extract(member, tmp)
    os.rename(tmp, data)
    print(data)


if __name__ == "__main__":
    if sys.argv[1] == "read":
        read(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "fetch":
        fetch(sys.argv[2])
    else:
        sys.exit(f"unknown command {sys.argv[1]}")

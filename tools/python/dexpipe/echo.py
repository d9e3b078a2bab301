"""`dexpipe echo` from Python: one line per valid message of a stream of a running pipeline.

    python3 -m dexpipe.echo plant/state [--prefix P] [-n N]

Each line is `key value` pairs; floats are printed exactly (Python's shortest round-trip
form), lists as `[a, b]`. `plant/state` prints `seq`, `stamp_ns`, `sim_time_ns`,
`object_status`, `status`, `position_m` and `force_n` of the valid fingers; `camera/frame`
prints `seq`, `stamp_ns`, `width_px`, `height_px`, `stride_bytes` and `mean_grey` (over the
`stride * height` bytes, read in place through numpy); other streams print their header and
top-level scalar fields.
"""

import argparse
import ctypes
import os
import sys

from . import messages as m
from .transport import Transport, prefix_from_env


def _enum_name(enum_type, value):
    try:
        return enum_type(value).name.lower()
    except ValueError:
        return "?"


def describe(stream, message):
    """The `key value` line of one received message (`Received` or `Frame`)."""
    if stream == "camera/frame":
        h = message.header
        return (f"seq {h.header.seq} stamp_ns {h.header.stamp_ns} width_px {h.width_px} "
                f"height_px {h.height_px} stride_bytes {h.stride_bytes} "
                f"mean_grey {float(message.rows.mean())!r}")
    if stream == "plant/state":
        fingers = message.fingers[:message.num_fingers]
        return (f"seq {message.header.seq} stamp_ns {message.header.stamp_ns} "
                f"sim_time_ns {message.sim_time_ns} "
                f"object_status {_enum_name(m.ObjectStatus, message.object_status)} "
                f"status {_enum_name(m.PlantStatus, message.status)} "
                f"position_m {[f.position_m for f in fingers]!r} "
                f"force_n {[f.force_n for f in fingers]!r}")
    msg = message.message
    parts = [f"seq {msg.header.seq} stamp_ns {msg.header.stamp_ns}"]
    for name, ctype in type(msg)._fields_:
        if name != "header" and issubclass(ctype, (ctypes.c_uint32, ctypes.c_uint64,
                                                   ctypes.c_double)):
            parts.append(f"{name} {getattr(msg, name)!r}")
    if isinstance(msg, m.Health):
        parts.append(f"process {msg.process_name()} text {msg.status()!r}")
    return " ".join(parts)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python3 -m dexpipe.echo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("service", help="e.g. plant/state, camera/frame, health/<process>")
    parser.add_argument("--prefix", default=prefix_from_env(), help="the run's prefix")
    parser.add_argument("-n", "--count", type=int, help="stop after N messages")
    args = parser.parse_args(argv)
    seen = 0
    with Transport(f"dexpipe-py-echo-{os.getpid()}", args.prefix) as transport:
        subscriber = transport.subscribe(args.service)
        waiter = transport.waiter()
        waiter.attach(subscriber)
        while args.count is None or seen < args.count:
            fired = waiter.wait(0.5)
            if fired is None:
                break
            while (args.count is None or seen < args.count) and \
                    (message := subscriber.receive()) is not None:
                print(describe(args.service, message), flush=True)
                message.sample.delete()
                seen += 1
        waiter.close()
    if subscriber.invalid_count:
        print(f"dropped {subscriber.invalid_count} invalid messages "
              f"(last: {subscriber.last_error})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

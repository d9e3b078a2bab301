"""The child-process contract (ARCHITECTURE.md) for a Python process the supervisor starts:
`--settings FILE` (the TOML table `[processes.<name>.settings]` with the run's `[world]` and
`[hand]` beside it), `--check` (validate the settings and exit 0, or 2 with the reason on
stderr, without touching IPC), the run's prefix from `DEXPIPE_PREFIX`, and a `Health`
heartbeat on `health/<name>` every 100 ms whose first beat is the readiness.
"""

import argparse
import os
import sys
import tomllib

from . import messages as m
from . import services as s
from .transport import Transport, monotonic_now_ns


class InvalidSetting(ValueError):
    """A settings value out of range; `key` is relative to the process's table."""

    def __init__(self, key, reason):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


class Heartbeat:
    """Publishes the process's `Health` on `health/<process>`, at most once per period."""

    def __init__(self, transport):
        self.transport = transport
        self.publisher = transport.publish(s.health_service_name(transport.process))
        self.msgs_in = 0
        self.msgs_out = 0
        self.invalid_in = 0
        self.missed_in = 0
        self.last_latency_ns = 0
        self.last_cycle_ns = 0
        self._next_ns = 0

    def beat(self, state, text):
        """Publishes one heartbeat now."""
        def fill(h):
            h.pid = os.getpid()
            h.state = int(state)
            h.msgs_in = self.msgs_in
            h.msgs_out = self.msgs_out
            h.invalid_in = self.invalid_in
            h.missed_in = self.missed_in
            h.last_latency_ns = self.last_latency_ns
            h.last_cycle_ns = self.last_cycle_ns
            m.write_text(h.process, self.transport.process)
            m.write_text(h.status_text, text)
        self.publisher.publish(fill)
        self._next_ns = monotonic_now_ns() + int(s.HEARTBEAT_PERIOD_S * 1e9)

    def due(self):
        return monotonic_now_ns() >= self._next_ns

    def beat_if_due(self, health):
        """Publishes `health()` (a `(ProcessState, text)`) when a period has passed."""
        if self.due():
            self.beat(*health())


def load_settings(path):
    """The settings file: (the process's own keys, the `[world]` table, the `[hand]` table)."""
    if path is None:
        return {}, {}, {}
    with open(path, "rb") as f:
        table = tomllib.load(f)
    world = table.pop("world", {})
    hand = table.pop("hand", {})
    return table, world, hand


def main(default_name, description, validate, run):
    """Runs a Python process under the child contract: parses `--settings FILE` and
    `--check`, calls `validate(settings, world, hand)` (raises `InvalidSetting`), and then
    `run(transport, settings, world, hand)` with a `Transport` named after the process
    (`DEXPIPE_PROCESS`, else `default_name`). Exits 0, 1 (the run failed) or 2 (settings)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--settings", metavar="FILE", help="the process's settings (TOML)")
    parser.add_argument("--check", action="store_true",
                        help="validate the settings and exit without touching IPC")
    args = parser.parse_args()
    name = os.environ.get("DEXPIPE_PROCESS", default_name)
    try:
        settings, world, hand = load_settings(args.settings)
        validated = validate(settings, world, hand)
    except InvalidSetting as err:
        print(f"{name}: invalid settings: processes.{name}.settings.{err}", file=sys.stderr)
        sys.exit(2)
    except (OSError, tomllib.TOMLDecodeError) as err:
        print(f"{name}: cannot read the settings {args.settings}: {err}", file=sys.stderr)
        sys.exit(2)
    if args.check:
        sys.exit(0)
    try:
        with Transport(name) as transport:
            run(transport, validated, world, hand)
    except Exception as err:  # the process's one report of a failure
        print(f"{name}: {err}", file=sys.stderr)
        sys.exit(1)
    sys.exit(0)

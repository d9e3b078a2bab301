"""The iceoryx2 transport of the dexpipe contract in Python, the counterpart of
`dexpipe-runtime`: a node under the run's prefix, typed publishers and subscribers that open
each service with its one definition, the paired event services, and the checks every
subscriber applies.

What has to agree with the Rust side for a service to open (and it does, by construction):

- the iceoryx2 config's global prefix is the run's (`DEXPIPE_PREFIX`, default `dexpipe_`);
  service names are the plain stream names (`plant/state`);
- the payload type name, size and alignment: `ipc_types::messages::<Type>` for a message
  (`messages.Payload.type_name`), and for `camera/frame` a dynamic slice of `u8` with the user
  header `ipc_types::messages::FrameHeader`; no user header is `()`;
- the QoS of `services` (history, subscriber buffer, publishers, subscribers, nodes, safe
  overflow), on the publish-subscribe service and on its paired event service (notifiers =
  publishers, listeners = subscribers, nodes);
- every sent message raises an event on the paired event service: the Rust nodes sleep in a
  WaitSet on their listeners and would never see a message that did not.
"""

import ctypes
import os
import time

import iceoryx2 as iox2
import numpy as np

from . import messages as m
from . import services as s

PREFIX_ENV = "DEXPIPE_PREFIX"
DEFAULT_PREFIX = "dexpipe_"


class TransportError(RuntimeError):
    """A service or port could not be opened, or a send failed."""


def prefix_from_env():
    """The prefix named by `DEXPIPE_PREFIX`, else `dexpipe_`."""
    return os.environ.get(PREFIX_ENV, DEFAULT_PREFIX)


def config_for_prefix(prefix):
    """The iceoryx2 configuration of a run with `prefix` (the global config, prefix replaced,
    as `dexpipe_runtime::config_for_prefix` makes it)."""
    config = iox2.config.global_config()
    config.global_cfg.prefix = iox2.FileName.new(prefix)
    return config


def monotonic_now_ns():
    """`CLOCK_MONOTONIC`, ns: the clock of every stamp."""
    return time.monotonic_ns()


class _Checker:
    """Per-subscriber input bookkeeping, as the Rust `InputChecker`: validation, sequence
    order per publisher, counters."""

    TRACKED_PUBLISHERS = 8

    def __init__(self, service):
        self.service = service
        self.last_seq = {}
        self.accepted = 0
        self.invalid = 0
        self.missed = 0
        self.last_error = None

    def check(self, origin, header, validate):
        last = self.last_seq.get(origin)
        in_order = last is None or header.seq > last
        if in_order:
            if last is not None and header.seq > last + 1:
                self.missed += header.seq - last - 1
            if last is None and len(self.last_seq) == self.TRACKED_PUBLISHERS:
                self.last_seq.pop(next(iter(self.last_seq)))
            self.last_seq[origin] = header.seq
        try:
            validate()
        except m.InvalidMessage as err:
            self.invalid += 1
            self.last_error = err
            return False
        if not in_order:
            self.invalid += 1
            self.last_error = m.InvalidMessage("header.seq", f"out of order ({header.seq})")
            return False
        self.accepted += 1
        return True


class Received:
    """A message received in place in shared memory: `message` is the ctypes structure over
    the sample (no copy), valid while this object lives. Attribute access is forwarded."""

    __slots__ = ("sample", "message")

    def __init__(self, sample, message):
        self.sample = sample
        self.message = message

    def __getattr__(self, name):
        return getattr(self.message, name)

    def copy(self):
        """A copy of the message that outlives the sample."""
        return type(self.message).from_buffer_copy(self.message)


class Frame:
    """A camera frame received in place: `header` is the `FrameHeader`, `pixels` a read-only
    `height x width` numpy view of the shared-memory pixels (no copy; rows are `stride`
    bytes apart), `rows` the same with each row's padding (`height x stride`). They stay
    valid while the frame (or an array of it) lives."""

    __slots__ = ("sample", "header", "pixels", "rows", "raw")

    def __init__(self, sample, header, raw):
        self.sample = sample
        self.header = header
        # `raw` holds `sample`, so every view of it keeps the sample alive.
        self.raw = raw
        flat = np.frombuffer(raw, dtype=np.uint8, count=header.payload_len())
        flat.flags.writeable = False
        self.rows = flat.reshape(header.height_px, header.stride_bytes)
        self.pixels = self.rows[:, :header.width_px]


def _raw_bytes(address, length, owner):
    raw = (ctypes.c_uint8 * length).from_address(address)
    raw._dexpipe_owner = owner
    return raw


class Subscriber:
    """A subscriber of one service. Every message is validated and checked for order; an
    invalid one is counted (`invalid_count`) and dropped."""

    def __init__(self, transport, definition, name):
        self.definition = definition
        self.name = name
        # The listener first, as in Rust: a sample can reach the subscriber from the moment
        # it exists, and its notification must find the listener there.
        self.listener = transport._event(definition, name).listener_builder().create()
        self.subscriber = transport._pubsub(definition, name).subscriber_builder().create()
        self._checker = _Checker(name)
        transport._ports.extend([self.listener, self.subscriber])

    def _next_sample(self):
        sample = self.subscriber.receive()
        if sample is None:
            self.listener.try_wait()
            sample = self.subscriber.receive()
        return sample

    def receive(self):
        """The next valid message, in place in shared memory (`Received`, or `Frame` on
        `camera/frame`), or None. iceoryx2 lends a subscriber at most 2 samples at a time
        (the services' default): drop a received message before taking a third, or copy
        it (`receive_all`)."""
        while True:
            sample = self._next_sample()
            if sample is None:
                return None
            origin = sample.header.publisher_id.value
            if self.definition.is_frame:
                header = m.FrameHeader.from_address(sample.user_header_ptr)
                length = sample.payload().len()
                ok = self._checker.check(origin, header.header,
                                         lambda: m.validate_frame(header, length))
                if ok:
                    raw = _raw_bytes(sample.payload_ptr, length, sample)
                    return Frame(sample, header, raw)
            else:
                message = self.definition.message.from_address(sample.payload_ptr)
                ok = self._checker.check(origin, message.header, lambda: m.validate(message))
                if ok:
                    return Received(sample, message)
            # Dropped: the loan goes back at once.
            sample.delete()

    def receive_all(self):
        """Copies of every valid message waiting, oldest first (not `camera/frame`)."""
        if self.definition.is_frame:
            raise TransportError("camera/frame: receive frames one at a time")
        out = []
        while (message := self.receive()) is not None:
            out.append(message.copy())
            message.sample.delete()
        return out

    def latest(self):
        """The newest valid message waiting, in place (older ones are consumed), or None."""
        newest = None
        while (message := self.receive()) is not None:
            if newest is not None:
                newest.sample.delete()
            newest = message
        return newest

    def latest_copy(self):
        """A copy of the newest valid message waiting (the loan is returned), or None."""
        newest = self.latest()
        if newest is None:
            return None
        copy = newest.copy()
        newest.sample.delete()
        return copy

    @property
    def accepted_count(self):
        return self._checker.accepted

    @property
    def invalid_count(self):
        return self._checker.invalid

    @property
    def missed_count(self):
        return self._checker.missed

    @property
    def last_error(self):
        return self._checker.last_error


class Publisher:
    """A publisher of one service: each message is written in place into a loaned, zeroed
    shared-memory sample, stamped, validated, sent, and announced on the event service."""

    def __init__(self, transport, definition, name, max_frame_bytes=None):
        if definition.is_frame and not max_frame_bytes:
            raise TransportError("a camera/frame publisher needs max_frame_bytes")
        self.definition = definition
        self.name = name
        builder = transport._pubsub(definition, name).publisher_builder()
        if definition.is_frame:
            builder = builder.initial_max_slice_len(max_frame_bytes).allocation_strategy(
                iox2.AllocationStrategy.Static)
        self.publisher = builder.create()
        self.notifier = transport._event(definition, name).notifier_builder().create()
        self.capacity = max_frame_bytes
        self.seq = 0
        transport._ports.extend([self.notifier, self.publisher])

    def _stamp(self, header, origin_stamp_ns):
        now = monotonic_now_ns()
        header.seq = self.seq + 1
        header.stamp_ns = now
        header.origin_stamp_ns = now if origin_stamp_ns is None else min(origin_stamp_ns, now)
        header.schema_version = m.SCHEMA_VERSION

    def publish(self, fill, origin_stamp_ns=None, validate=True):
        """Publishes one message written in place by `fill(message)` into a zeroed sample.
        `origin_stamp_ns` is the stamp of the input it was derived from (None for a
        source). With `validate` (the default) a message that breaks the schema raises
        `InvalidMessage` and is not sent. Returns the message's `seq`."""
        if self.definition.is_frame:
            raise TransportError("camera/frame: use publish_frame")
        sample = self.publisher.loan_uninit()
        size = ctypes.sizeof(self.definition.message)
        ctypes.memset(sample.payload_ptr, 0, size)
        message = self.definition.message.from_address(sample.payload_ptr)
        fill(message)
        self._stamp(message.header, origin_stamp_ns)
        if validate:
            m.validate(message)
        return self._send(sample.assume_init())

    def publish_frame(self, header, render, origin_stamp_ns=None):
        """Publishes one `camera/frame`: `header` (a `FrameHeader`) describes it and
        `render(pixels)` writes the `height x stride` uint8 numpy view of the sample in
        place. Returns the frame's `seq`."""
        if not self.definition.is_frame:
            raise TransportError(f"{self.name} carries no frames")
        length = header.payload_len()
        if length > self.capacity:
            raise TransportError(f"a frame of {length} bytes exceeds {self.capacity}")
        sample = self.publisher.loan_slice_uninit(length)
        raw = _raw_bytes(sample.payload_ptr, length, sample)
        render(np.frombuffer(raw, dtype=np.uint8).reshape(header.height_px,
                                                           header.stride_bytes))
        ctypes.memmove(sample.user_header_ptr, ctypes.addressof(header), ctypes.sizeof(header))
        user_header = m.FrameHeader.from_address(sample.user_header_ptr)
        self._stamp(user_header.header, origin_stamp_ns)
        m.validate_frame(user_header, length)
        return self._send(sample.assume_init())

    def _send(self, sample):
        sample.send()
        self.seq += 1
        self.notifier.notify()
        return self.seq


class Transport:
    """One process's connection to a pipeline run: an iceoryx2 node named `process` under
    `prefix` (default: `DEXPIPE_PREFIX`, else `dexpipe_`). `close()` (or leaving a `with`
    block) releases every port and the node, and with them the shared memory."""

    def __init__(self, process, prefix=None):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.process = process
        self.prefix = prefix_from_env() if prefix is None else prefix
        self.config = config_for_prefix(self.prefix)
        self._ports = []
        self._services = []
        try:
            self.node = (iox2.NodeBuilder.new()
                         .name(iox2.NodeName.new(process))
                         .config(self.config)
                         .signal_handling_mode(
                             iox2.SignalHandlingMode.HandleTerminationRequests)
                         .create(iox2.ServiceType.Ipc))
        except Exception as err:
            raise TransportError(f"node {process!r} under prefix {self.prefix!r}: {err!r}")

    def __enter__(self):
        return self

    def __exit__(self, *_):
        self.close()

    def close(self):
        """Releases the ports (newest first), the services and the node."""
        for port in reversed(self._ports):
            port.delete()
        self._ports.clear()
        # Service factories and the node are released with their last reference.
        self._services.clear()
        self.node = None

    def _event(self, definition, name):
        q = definition.qos
        try:
            service = (self.node.service_builder(iox2.ServiceName.new(name)).event()
                       .max_notifiers(q.max_publishers)
                       .max_listeners(q.max_subscribers)
                       .max_nodes(q.max_nodes)
                       .open_or_create())
        except Exception as err:
            raise TransportError(f"event service {name}: {err!r}") from None
        self._services.append(service)
        return service

    def _pubsub(self, definition, name):
        q = definition.qos
        builder = self.node.service_builder(iox2.ServiceName.new(name))
        if definition.is_frame:
            builder = (builder.publish_subscribe(iox2.Slice[ctypes.c_uint8])
                       .user_header(definition.message))
        else:
            builder = builder.publish_subscribe(definition.message)
        try:
            service = (builder.history_size(q.history)
                       .subscriber_max_buffer_size(q.subscriber_buffer)
                       .max_publishers(q.max_publishers)
                       .max_subscribers(q.max_subscribers)
                       .max_nodes(q.max_nodes)
                       .enable_safe_overflow(q.safe_overflow)
                       .open_or_create())
        except Exception as err:
            raise TransportError(f"service {name}: {err!r}") from None
        self._services.append(service)
        return service

    def subscribe(self, stream):
        """A subscriber of `stream` (`plant/state`, `camera/frame`, `health/<process>`)."""
        return Subscriber(self, s.service(stream), stream)

    def publish(self, stream, max_frame_bytes=None):
        """A publisher of `stream`; a `camera/frame` one needs `max_frame_bytes`."""
        return Publisher(self, s.service(stream), stream, max_frame_bytes)

    def waiter(self):
        return Waiter()


class Waiter:
    """Sleeps until a subscriber has input or an interval is due (an iceoryx2 WaitSet: no
    busy poll). `wait` returns the subscribers with input, or None on SIGINT/SIGTERM."""

    def __init__(self):
        self.waitset = (iox2.WaitSetBuilder.new()
                        .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
                        .create(iox2.ServiceType.Ipc))
        self._attached = []
        self._fresh = []

    def attach(self, subscriber):
        guard = self.waitset.attach_notification(subscriber.listener)
        self._attached.append((guard, subscriber))
        # What reached the subscriber before it was attached is reported on the first wait.
        self._fresh.append(subscriber)
        return subscriber

    def wait(self, timeout_s):
        fired = list(self._fresh)
        self._fresh.clear()
        if fired:
            return fired
        ids, result = self.waitset.wait_and_process_with_timeout(
            iox2.Duration.from_secs_f64(timeout_s))
        if result == iox2.WaitSetRunResult.Interrupt:
            # Interrupted by a signal: SIGINT/SIGTERM, or one that is none (the SIGCONT
            # after a SIGSTOP). The next look checks for a termination request first.
            more, result = self.waitset.wait_and_process_with_timeout(
                iox2.Duration.from_secs_f64(0.0))
            ids = list(ids) + list(more)
        if result == iox2.WaitSetRunResult.TerminationRequest:
            return None
        for attachment in ids:
            for guard, subscriber in self._attached:
                if attachment.has_event_from(guard) and subscriber not in fired:
                    fired.append(subscriber)
        return fired

    def close(self):
        for guard, _ in reversed(self._attached):
            guard.delete()
        self._attached.clear()
        self.waitset.delete()

"""dexpipe from Python: join a running pipeline over the same iceoryx2 shared memory as the
Rust processes, zero-copy.

    import dexpipe
    with dexpipe.Transport("my-watcher") as t:        # prefix from DEXPIPE_PREFIX
        states = t.subscribe("plant/state")
        waiter = t.waiter(); waiter.attach(states)
        while waiter.wait(1.0) is not None:
            for state in states.receive_all():
                print(state.header.seq, [f.force_n for f in state.fingers[:state.num_fingers]])

`messages` holds the ctypes structures (the layouts of ipc-types, checked against
`dexpipe layouts` by `python3 -m dexpipe.layouts`), `services` the service definitions,
`transport` the node, publishers and subscribers, `node` the child-process contract for a
process the supervisor starts.
"""

from .messages import *  # noqa: F401,F403
from .messages import InvalidMessage, SCHEMA_VERSION, validate, validate_frame  # noqa: F401
from .services import SERVICES, STREAMS, health_service_name, service  # noqa: F401
from .transport import (DEFAULT_PREFIX, PREFIX_ENV, Frame, Publisher, Received,  # noqa: F401
                        Subscriber, Transport, TransportError, Waiter, monotonic_now_ns,
                        prefix_from_env)

__version__ = "0.1.0"

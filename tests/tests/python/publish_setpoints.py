"""Publishes force/setpoints from Python for tests/tests/python.rs: `VALID` well-formed ones
(each announced on the event service), prints `valid sent`, waits for a line on stdin, then
publishes one malformed (num_contacts over capacity, sent unvalidated), prints `malformed
sent` and waits for a last line before it closes. The prefix is DEXPIPE_PREFIX's."""

import sys

import dexpipe
from dexpipe import messages as m


def main():
    valid = int(sys.argv[1])
    with dexpipe.Transport("py-setpoints") as transport:
        publisher = transport.publish("force/setpoint")

        def fill(sp):
            sp.plan_seq = 1
            sp.status = m.AllocationStatus.OPTIMAL
            sp.num_contacts = 3
            for i, normal_n in enumerate((1.0, 2.0, 3.0)):
                sp.forces_n[i][0] = normal_n
            sp.norm_n = 14.0 ** 0.5

        for _ in range(valid):
            publisher.publish(fill)
        print("valid sent", flush=True)
        sys.stdin.readline()

        def malformed(sp):
            fill(sp)
            sp.num_contacts = m.MAX_CONTACTS + 1
        publisher.publish(malformed, validate=False)
        print("malformed sent", flush=True)
        sys.stdin.readline()


if __name__ == "__main__":
    main()

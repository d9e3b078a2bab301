"""Unit tests of the Python client without a Rust process: the layout comparison fails on
every kind of drift, validation follows the Rust rules, and a publisher and a subscriber of
this package talk over iceoryx2 (events included, invalid messages counted and dropped, frame
pixels a view on the shared memory).

Run: python3 -m unittest discover -s tools/python/tests (cargo test runs it:
tests/tests/python.rs)."""

import copy
import ctypes
import math
import os
import shutil
import unittest

import numpy as np

import dexpipe
from dexpipe import layouts
from dexpipe import messages as m


def consistent_wire_format():
    """The wire format this package expects, as `dexpipe layouts` would print it."""
    return {"schema_version": m.SCHEMA_VERSION, "types": layouts.python_types(),
            "services": layouts.python_services()}


class LayoutComparison(unittest.TestCase):
    def test_agreeing_layouts_have_no_difference(self):
        self.assertEqual(layouts.differences(consistent_wire_format()), [])

    def test_every_kind_of_drift_is_a_difference(self):
        def drifted(change):
            wire = copy.deepcopy(consistent_wire_format())
            change(wire)
            return layouts.differences(wire)

        def field(wire, type_name, field_name):
            ty = next(t for t in wire["types"] if t["name"] == type_name)
            return next(f for f in ty["fields"] if f["name"] == field_name)

        def ty(wire, type_name):
            return next(t for t in wire["types"] if t["name"] == type_name)

        def service(wire, name):
            return next(s for s in wire["services"] if s["name"] == name)

        cases = {
            "schema version bump": lambda w: w.update(schema_version=m.SCHEMA_VERSION + 1),
            "size": lambda w: ty(w, "PlantState").update(size=544),
            "alignment": lambda w: ty(w, "MsgHeader").update(align=16),
            "offset": lambda w: field(w, "ForceSetpoint", "forces_n").update(offset=40),
            "field type": lambda w: field(w, "Contour", "points_px").update(
                type="[[f64; 2]; 4096]"),
            "field size": lambda w: field(w, "Health", "process").update(size=64),
            "new field": lambda w: ty(w, "FingerState")["fields"].append(
                {"name": "torque_nm", "offset": 48, "size": 8, "type": "f64"}),
            "renamed field": lambda w: field(w, "PlantState", "status").update(name="state"),
            "new type": lambda w: w["types"].append(
                {"name": "Wrench", "size": 48, "align": 8, "fields": []}),
            "type name": lambda w: service(w, "plant/state").update(
                payload_type_name="ipc_types::messages::plant::PlantState"),
            "user header": lambda w: service(w, "camera/frame").update(user_header_size=296),
            "qos": lambda w: service(w, "force/setpoint")["qos"].update(subscriber_buffer=128),
            "new service": lambda w: w["services"].append(
                dict(service(w, "plant/state"), name="plant/wrench")),
        }
        for what, change in cases.items():
            with self.subTest(what):
                self.assertNotEqual(drifted(change), [], what)


def valid_state():
    state = m.PlantState()
    state.header.seq = 1
    state.header.stamp_ns = 10
    state.header.origin_stamp_ns = 10
    state.header.schema_version = m.SCHEMA_VERSION
    state.status = m.PlantStatus.OK
    state.num_fingers = 3
    for i in range(4):
        for j in range(4):
            state.world_from_camera[i][j] = m.IDENTITY_TRANSFORM[i][j]
            state.world_from_object[i][j] = m.IDENTITY_TRANSFORM[i][j]
    return state


class Validation(unittest.TestCase):
    def test_the_rust_rules(self):
        m.validate(valid_state())
        cases = [
            ("header.schema_version", lambda s: setattr(s.header, "schema_version", 2)),
            ("header.seq", lambda s: setattr(s.header, "seq", 0)),
            ("header.origin_stamp_ns", lambda s: setattr(s.header, "origin_stamp_ns", 11)),
            ("status", lambda s: setattr(s, "status", 9)),
            ("num_fingers", lambda s: setattr(s, "num_fingers", 5)),
            ("fingers", lambda s: setattr(s.fingers[2], "force_n", math.nan)),
            ("fingers.in_contact", lambda s: setattr(s.fingers[0], "in_contact", 2)),
            ("world_from_object", lambda s: s.world_from_object[3].__setitem__(3, math.inf)),
        ]
        for field, change in cases:
            with self.subTest(field):
                state = valid_state()
                change(state)
                with self.assertRaises(m.InvalidMessage) as raised:
                    m.validate(state)
                self.assertEqual(raised.exception.field, field)
        # A finger past num_fingers is not looked at.
        state = valid_state()
        state.fingers[3].force_n = math.nan
        m.validate(state)


def unique_prefix(test):
    return f"dxpy_{test}_{os.getpid()}_"


def remove_resources(prefix):
    """Removes what iceoryx2 keeps of `prefix` after every node closed (its node counter);
    returns what was found besides."""
    found = []
    for root in ("/dev/shm", "/tmp/iceoryx2"):
        for dirpath, dirnames, filenames in os.walk(root):
            for name in filenames + dirnames:
                if name.startswith(prefix):
                    path = os.path.join(dirpath, name)
                    if "_node." not in name or not name.endswith(".global_mgmt"):
                        found.append(path)
                    if os.path.isdir(path):
                        shutil.rmtree(path, ignore_errors=True)
                    elif os.path.exists(path):
                        os.remove(path)
    return found


class RoundTrip(unittest.TestCase):
    def test_messages_events_and_invalid_ones(self):
        prefix = unique_prefix("roundtrip")
        self.addCleanup(remove_resources, prefix)
        with dexpipe.Transport("py-roundtrip", prefix) as t:
            subscriber = t.subscribe("force/setpoint")
            waiter = t.waiter()
            waiter.attach(subscriber)
            # Nothing yet: the first wait reports the attach, then it times out.
            self.assertEqual(waiter.wait(0.01), [subscriber])
            self.assertIsNone(subscriber.receive())
            self.assertEqual(waiter.wait(0.01), [])
            publisher = t.publish("force/setpoint")

            def fill(sp):
                sp.status = m.AllocationStatus.OPTIMAL
                sp.num_contacts = 3
                sp.forces_n[1][0] = 1.5
            self.assertEqual(publisher.publish(fill), 1)
            def malformed(sp):
                fill(sp)
                sp.num_contacts = 7
            # A malformed one is refused before it is sent ...
            with self.assertRaises(m.InvalidMessage):
                publisher.publish(malformed)
            # ... unless asked for, and then the subscriber drops and counts it.
            publisher.publish(malformed, validate=False)
            self.assertEqual(publisher.publish(fill), 3)
            # The sends raised events.
            self.assertEqual(waiter.wait(1.0), [subscriber])
            received = subscriber.receive_all()
            self.assertEqual([r.header.seq for r in received], [1, 3])
            self.assertEqual(received[0].forces_n[1][0], 1.5)
            self.assertEqual(subscriber.invalid_count, 1)
            self.assertEqual(subscriber.last_error.field, "num_contacts")
            del received
            waiter.close()
        self.assertEqual(remove_resources(prefix), [])

    def test_frames_are_numpy_views_on_the_shared_memory(self):
        prefix = unique_prefix("frames")
        self.addCleanup(remove_resources, prefix)
        with dexpipe.Transport("py-frames", prefix) as t:
            subscriber = t.subscribe("camera/frame")
            publisher = t.publish("camera/frame", max_frame_bytes=64 * 48)
            header = m.FrameHeader()
            header.width_px, header.height_px, header.stride_bytes = 60, 48, 64
            header.format = m.PixelFormat.MONO8
            expected = (np.arange(48 * 64) % 251).astype(np.uint8).reshape(48, 64)
            publisher.publish_frame(header, lambda pixels: pixels.__setitem__(..., expected))
            frame = subscriber.receive()
            self.assertIsNotNone(frame)
            self.assertEqual(frame.header.header.seq, 1)
            self.assertEqual(frame.pixels.shape, (48, 60))
            np.testing.assert_array_equal(frame.pixels, expected[:, :60])
            # No copy: the array's memory is the sample's.
            address = frame.pixels.__array_interface__["data"][0]
            self.assertEqual(address, frame.sample.payload_ptr)
            self.assertFalse(frame.pixels.flags.writeable)
            del frame
        self.assertEqual(remove_resources(prefix), [])


if __name__ == "__main__":
    unittest.main()

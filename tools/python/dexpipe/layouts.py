"""Compares the Python structures and service definitions with the Rust wire format (the JSON
of `dexpipe layouts`): every structure's size, alignment and fields (name, offset, size,
type), every service's payload type name, sizes and QoS, and the schema version.

    dexpipe layouts > layouts.json && python3 -m dexpipe.layouts layouts.json

exits 0 when they agree, 1 with one line per difference otherwise.
"""

import ctypes
import json
import sys

from . import messages as m
from . import services as s

_SCALARS = {
    ctypes.c_uint8: "u8",
    ctypes.c_uint32: "u32",
    ctypes.c_uint64: "u64",
    ctypes.c_float: "f32",
    ctypes.c_double: "f64",
}


def rust_type_name(ctype):
    """The Rust spelling of a ctypes type, as `dexpipe layouts` writes field types."""
    if ctype in _SCALARS:
        return _SCALARS[ctype]
    if issubclass(ctype, ctypes.Array):
        return f"[{rust_type_name(ctype._type_)}; {ctype._length_}]"
    if issubclass(ctype, ctypes.Structure):
        return ctype.__name__
    raise TypeError(f"no Rust name for {ctype!r}")


def python_types():
    """The Python side in the shape of the JSON's `types`."""
    out = []
    for struct in m.STRUCTURES:
        fields = []
        for name, ctype in struct._fields_:
            descriptor = getattr(struct, name)
            fields.append({"name": name, "offset": descriptor.offset, "size": descriptor.size,
                           "type": rust_type_name(ctype)})
        out.append({"name": struct.__name__, "size": ctypes.sizeof(struct),
                    "align": ctypes.alignment(struct), "fields": fields})
    return out


def python_services():
    """The Python side in the shape of the JSON's `services`."""
    out = []
    for d in s.SERVICES:
        if d.is_frame:
            payload = ("u8", 1, 1, True)
            header = (d.message.type_name(), ctypes.sizeof(d.message),
                      ctypes.alignment(d.message))
        else:
            payload = (d.message.type_name(), ctypes.sizeof(d.message),
                       ctypes.alignment(d.message), False)
            header = ("()", 0, 1)
        q = d.qos
        out.append({
            "name": d.name, "message": d.message.__name__,
            "payload_type_name": payload[0], "payload_size": payload[1],
            "payload_align": payload[2], "payload_is_slice": payload[3],
            "user_header_type_name": header[0], "user_header_size": header[1],
            "user_header_align": header[2],
            "qos": {"history": q.history, "subscriber_buffer": q.subscriber_buffer,
                    "max_publishers": q.max_publishers, "max_subscribers": q.max_subscribers,
                    "max_nodes": q.max_nodes, "safe_overflow": q.safe_overflow},
        })
    return out


def _compare_lists(kind, rust, python, compare_item):
    diffs = []
    rust_by_name = {item["name"]: item for item in rust}
    python_by_name = {item["name"]: item for item in python}
    for name in rust_by_name:
        if name not in python_by_name:
            diffs.append(f"{kind} {name}: missing on the Python side")
    for name in python_by_name:
        if name not in rust_by_name:
            diffs.append(f"{kind} {name}: not in the Rust wire format")
    for name, r in rust_by_name.items():
        if name in python_by_name:
            diffs.extend(compare_item(f"{kind} {name}", r, python_by_name[name]))
    return diffs


def _compare_scalars(where, rust, python, keys):
    return [f"{where}: {key} is {python.get(key)!r} in Python, {rust.get(key)!r} in Rust"
            for key in keys if rust.get(key) != python.get(key)]


def _compare_type(where, rust, python):
    diffs = _compare_scalars(where, rust, python, ["size", "align"])
    rust_fields = [f["name"] for f in rust["fields"]]
    python_fields = [f["name"] for f in python["fields"]]
    if rust_fields != python_fields:
        diffs.append(f"{where}: fields {python_fields} in Python, {rust_fields} in Rust")
    for rf, pf in zip(rust["fields"], python["fields"]):
        if rf["name"] == pf["name"]:
            diffs.extend(_compare_scalars(f"{where}.{rf['name']}", rf, pf,
                                          ["offset", "size", "type"]))
    return diffs


def _compare_service(where, rust, python):
    keys = ["message", "payload_type_name", "payload_size", "payload_align",
            "payload_is_slice", "user_header_type_name", "user_header_size",
            "user_header_align"]
    diffs = _compare_scalars(where, rust, python, keys)
    diffs.extend(_compare_scalars(f"{where} qos", rust["qos"], python["qos"],
                                  list(rust["qos"].keys() | python["qos"].keys())))
    return diffs


def differences(wire_format):
    """Every difference between the Rust wire format (the parsed JSON) and this package."""
    diffs = []
    if wire_format.get("schema_version") != m.SCHEMA_VERSION:
        diffs.append(f"schema_version is {m.SCHEMA_VERSION} in Python, "
                     f"{wire_format.get('schema_version')!r} in Rust")
    diffs.extend(_compare_lists("type", wire_format.get("types", []), python_types(),
                                _compare_type))
    diffs.extend(_compare_lists("service", wire_format.get("services", []),
                                python_services(), _compare_service))
    return diffs


def main(argv):
    if len(argv) != 2:
        print("usage: python3 -m dexpipe.layouts LAYOUTS.json (from `dexpipe layouts`; "
              "- reads stdin)", file=sys.stderr)
        return 2
    text = sys.stdin.read() if argv[1] == "-" else open(argv[1], encoding="utf-8").read()
    wire_format = json.loads(text)
    diffs = differences(wire_format)
    for diff in diffs:
        print(diff)
    if diffs:
        return 1
    print(f"the Python client agrees with the Rust wire format: schema version "
          f"{m.SCHEMA_VERSION}, {len(wire_format['types'])} types, "
          f"{len(wire_format['services'])} services")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

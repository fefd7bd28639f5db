"""Every Cyclone DDS configuration of the project keeps multicast off, and the ones tests and
the transport's own default use stay on loopback (lo, unicast discovery to 127.0.0.1 only).

    check_dds_configs.py TOP

Reads every *.xml file below TOP (build trees and dot folders left out) holding a <CycloneDDS> element, and the
built-in default kLoopbackOnly of firmware/ros2/src/dds_support.cpp (the C++ string literal,
joined). Exit 1 with one line per breach."""
import os
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

# The configurations that must be loopback only; the rest (a robot's network) only multicast-free.
LOOPBACK = ("tests/ros2/cyclonedds-loopback.xml", "firmware/ros2/src/dds_support.cpp")


def local(tag):
    return tag.rsplit("}", 1)[-1]


def find_all(root, name):
    return [e for e in root.iter() if local(e.tag) == name]


def builtin_default(path):
    """The kLoopbackOnly literal: adjacent C++ string literals, with \\" unescaped."""
    text = path.read_text(encoding="utf-8")
    m = re.search(r"kLoopbackOnly\s*=\s*((?:\s*\"(?:[^\"\\]|\\.)*\")+)\s*;", text)
    if not m:
        return None
    parts = re.findall(r"\"((?:[^\"\\]|\\.)*)\"", m.group(1))
    return "".join(parts).replace('\\"', '"')


def breaches(name, xml_text):
    root = ET.fromstring(xml_text)
    out = []
    multicast = [e.text.strip() for e in find_all(root, "AllowMulticast")]
    if multicast != ["false"]:
        out.append(f"{name}: AllowMulticast is {multicast or 'absent'}, not exactly one 'false'")
    if name in LOOPBACK:
        interfaces = [e.get("name") for e in find_all(root, "NetworkInterface")]
        peers = [e.get("Address") for e in find_all(root, "Peer")]
        if interfaces != ["lo"]:
            out.append(f"{name}: interfaces {interfaces}, not ['lo']")
        if peers != ["127.0.0.1"]:
            out.append(f"{name}: peers {peers}, not ['127.0.0.1']")
    return out


def main(top):
    top = pathlib.Path(top)
    configs = {}
    for folder, dirs, files in os.walk(top):
        dirs[:] = [d for d in dirs if not d.startswith(("build", "."))]  # build trees, .git
        for file in files:
            if file.endswith(".xml"):
                path = pathlib.Path(folder, file)
                text = path.read_text(encoding="utf-8", errors="replace")
                if "<CycloneDDS" in text:
                    configs[path.relative_to(top).as_posix()] = text
    source = LOOPBACK[1]
    default = builtin_default(top / source)
    if default is None:
        print(f"{source}: no kLoopbackOnly literal found")
        return 1
    configs[source] = default
    problems = [p for name, text in sorted(configs.items()) for p in breaches(name, text)]
    for name in LOOPBACK:
        if name not in configs:
            problems.append(f"{name}: missing")
    for p in problems:
        print(p)
    print(f"check_dds_configs: {len(configs)} configurations, {len(problems)} breaches")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "."))

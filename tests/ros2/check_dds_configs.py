"""Every Cyclone DDS configuration of the project keeps multicast off, and the ones tests and
the transport's own default use stay on loopback (lo, unicast discovery to 127.0.0.1 only).

    check_dds_configs.py TOP

Reads every *.xml file below TOP (build trees and dot folders left out) holding a <CycloneDDS>
element, and every C++ constant of core/, hal/, firmware/ and tools/ whose string literal (adjacent
literals joined) is one, among them the built-in default kLoopbackOnly of
firmware/ros2/src/dds_support.cpp. Every CYCLONEDDS_URI=file:... that tests/, tools/ or the CMake
files set must name tests/ros2/cyclonedds-loopback.xml (the robot's configuration is for the
robot only). Exit 1 with one line per breach."""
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


LITERAL = re.compile(r"(\w+)\s*=\s*((?:\s*\"(?:[^\"\\]|\\.)*\")+)\s*;")


def source_configs(path):
    """{name: text} of the constants in a C++ file whose joined string literal is a Cyclone DDS
    configuration (\\" unescaped); printf conversions stay as they are."""
    text = path.read_text(encoding="utf-8", errors="replace")
    out, spans = {}, []
    for m in LITERAL.finditer(text):
        parts = re.findall(r"\"((?:[^\"\\]|\\.)*)\"", m.group(2))
        joined = "".join(parts).replace('\\"', '"')
        if "<CycloneDDS" in joined:
            out[m.group(1)] = joined
            spans.append(m.span(2))
    # A configuration put together in an expression cannot be read here: it must be a constant.
    for m in re.finditer(r"\"(?:[^\"\\]|\\.)*<CycloneDDS", text):
        if not any(a <= m.start() < b for a, b in spans):
            line = text.count("\n", 0, m.start()) + 1
            out[f"line {line}"] = "<unreadable: not a string constant>"
    return out


def breaches(name, xml_text):
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as e:
        return [f"{name}: not a readable Cyclone DDS configuration ({xml_text[:60]}: {e})"]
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


URI = re.compile(r"CYCLONEDDS_URI=[\"']?(file:[^\s\"']+)")


def uri_breaches(top):
    """Each CYCLONEDDS_URI=file:... in tests/, tools/ and CMake files not naming the loopback
    configuration."""
    out = []
    paths = [p for part in ("tests", "tools", "cmake") for p in (top / part).rglob("*")
             if p.is_file() and p.suffix in (".sh", ".py", ".toml", ".txt", ".cmake", "")]
    paths.append(top / "CMakeLists.txt")
    for path in sorted(paths):
        if any(part.startswith(("build", ".", "__pycache__")) for part in path.parts[len(top.parts):]) \
                or path.resolve() == pathlib.Path(__file__).resolve():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        for m in URI.finditer(text):
            if not m.group(1).endswith("/tests/ros2/cyclonedds-loopback.xml") and \
                    not m.group(1).endswith("}/cyclonedds-loopback.xml"):
                line = text.count("\n", 0, m.start()) + 1
                out.append(f"{path.relative_to(top).as_posix()}:{line}: CYCLONEDDS_URI="
                           f"{m.group(1)} is not tests/ros2/cyclonedds-loopback.xml")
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
    for part in ("core", "hal", "firmware", "tools"):
        for path in sorted((top / part).rglob("*.[ch]pp")):
            for const, text in source_configs(path).items():
                name = path.relative_to(top).as_posix()
                configs[name if const == "kLoopbackOnly" else f"{name}:{const}"] = text
    problems = [p for name, text in sorted(configs.items()) for p in breaches(name, text)]
    problems += uri_breaches(top)
    for name in LOOPBACK:
        if name not in configs:
            problems.append(f"{name}: missing")
    for p in problems:
        print(p)
    print(f"check_dds_configs: {len(configs)} configurations, {len(problems)} breaches")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "."))

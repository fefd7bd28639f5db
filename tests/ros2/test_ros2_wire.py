#!/usr/bin/env python3
"""What the transport announces on the wire, read from Wireshark's RTPS dissector.

Two transport processes (tclf_ros2_test_node) run on loopback in a domain of the test's own: one
in the root namespace reading corrections from tf, one in /other reading them from amcl_pose.
tshark captures every UDP packet of the domain's ports on every interface. The test then asserts,
from `tshark -V` (the dissector's output, not the transport's code):
  - every packet went from 127.0.0.1 to 127.0.0.1 (nothing left loopback);
  - the endpoints each process announced in SEDP (DATA(w) from ENTITYID_BUILTIN_PUBLICATIONS_WRITER,
    DATA(r) from ENTITYID_BUILTIN_SUBSCRIPTIONS_WRITER) are exactly the expected ones, with ROS 2's
    topic names ("rt" + fully qualified name), type names ("pkg::msg::dds_::T_") and QoS;
  - the participant carries rmw_cyclonedds_cpp's USER_DATA "enclave=/;".
The expected QoS is written here from the ROS 2 sources (docs/ros2.md cites them), apart from
the transport's endpoint table. A QoS the announcement leaves out has its DDSI-RTPS default
(DDSI-RTPS 2.5 §9.6.4, Table 9.12): reliability RELIABLE for writers and BEST_EFFORT for readers,
durability VOLATILE, history KEEP_LAST with depth 1.

  test_ros2_wire.py --node PATH [--domain N]     (CYCLONEDDS_URI must be the loopback config)
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

PATH = "nav_msgs::msg::dds_::Path_"
TF = "tf2_msgs::msg::dds_::TFMessage_"
ODOM = "nav_msgs::msg::dds_::Odometry_"
DIAG = "diagnostic_msgs::msg::dds_::DiagnosticArray_"
RESULT = "tclf_msgs::msg::dds_::TrajectoryRequestResult_"
POSE = "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"

# rclcpp::QoS(10) / rmw_qos_profile_default: reliable, volatile, keep last 10.
DEFAULT_10 = ("RELIABLE", "VOLATILE", 10)


def expected(ns, correction):
    """(reader|writer, topic) -> (type, reliability, durability, depth) for a node in ns."""
    e = {
        ("reader", f"rt{ns}/tclf/timed_path"): (PATH,) + DEFAULT_10,
        ("reader", f"rt{ns}/tclf/path"): (PATH,) + DEFAULT_10,
        ("reader", f"rt{ns}/tclf/timed_path_append"): (PATH,) + DEFAULT_10,
        ("reader", f"rt{ns}/tclf/path_append"): (PATH,) + DEFAULT_10,
        # tf2_ros::DynamicBroadcasterQoS: QoS(100), reliable, volatile.
        ("writer", "rt/tf"): (TF, "RELIABLE", "VOLATILE", 100),
        ("writer", f"rt{ns}/odom"): (ODOM,) + DEFAULT_10,
        # diagnostic_updater: create_publisher<DiagnosticArray>("/diagnostics", 1).
        ("writer", "rt/diagnostics"): (DIAG, "RELIABLE", "VOLATILE", 1),
        # Latched like nav2_amcl's amcl_pose, with rclcpp's default depth.
        ("writer", f"rt{ns}/tclf/request_results"): (RESULT, "RELIABLE", "TRANSIENT_LOCAL", 10),
    }
    if correction == "tf":
        # tf2_ros::DynamicListenerQoS: QoS(100), reliable, volatile.
        e[("reader", "rt/tf")] = (TF, "RELIABLE", "VOLATILE", 100)
    else:
        # nav2_amcl: QoS(KeepLast(1)).transient_local().reliable().
        e[("reader", f"rt{ns}/amcl_pose")] = (POSE, "RELIABLE", "TRANSIENT_LOCAL", 1)
    return e


def ports(domain):
    # DDSI-RTPS 2.5 §9.6.1.1: PB 7400 + DG 250 * domain, d0..d3 = 0, 10, 1, 11, PG 2 per index.
    base = 7400 + 250 * domain
    return base, base + 249


def sedp_endpoints(verbose_text):
    """Parses tshark -V: one dict per SEDP DATA submessage (writer/reader announcement)."""
    blocks = re.split(r"\n(?=\s+submessageId: )", verbose_text)
    endpoints = []
    for block in blocks:
        if not re.match(r"\s+submessageId: DATA \(", block):
            continue
        if "ENTITYID_BUILTIN_PUBLICATIONS_WRITER" in block:
            kind = "writer"
        elif "ENTITYID_BUILTIN_SUBSCRIPTIONS_WRITER" in block:
            kind = "reader"
        else:
            continue
        topic = re.search(r"^\s+topic: (\S+)$", block, re.M)
        type_name = re.search(r"^\s+typeName: (\S+)$", block, re.M)
        if not topic or not type_name:
            continue  # a dispose (no QoS), e.g. at shutdown
        ep = {"kind": kind, "topic": topic.group(1), "type": type_name.group(1),
              "reliability": "RELIABLE" if kind == "writer" else "BEST_EFFORT",
              "durability": "VOLATILE", "history": "KEEP_LAST", "depth": 1,
              "guid_prefix": None}
        section = None
        for line in block.splitlines():
            s = line.strip()
            m = re.match(r"^(PID_[A-Z_]+)$", s)
            if m:
                section = m.group(1)
                continue
            if section == "PID_RELIABILITY" and s.startswith("Kind: "):
                ep["reliability"] = s.split()[1].replace("_RELIABILITY_QOS", "")
            elif section == "PID_DURABILITY" and s.startswith("Durability: "):
                ep["durability"] = s.split()[1].replace("_DURABILITY_QOS", "")
            elif section == "PID_HISTORY" and s.startswith("Kind: "):
                ep["history"] = s.split()[1].replace("_HISTORY_QOS", "")
            elif section == "PID_HISTORY" and s.startswith("Depth: "):
                ep["depth"] = int(s.split()[1])
            elif section == "PID_ENDPOINT_GUID" and s.startswith("Endpoint GUID: "):
                ep["guid_prefix"] = " ".join(s.split()[2:5])
        endpoints.append(ep)
    return endpoints


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--node", required=True)
    parser.add_argument("--domain", type=int, default=1 + os.getpid() % 200)
    parser.add_argument("--seconds", type=float, default=1.5)  # SEDP on lo: milliseconds
    args = parser.parse_args()
    uri = os.environ.get("CYCLONEDDS_URI", "")
    with open(uri.removeprefix("file://")) as f:
        config = f.read()
    if "<AllowMulticast>false</AllowMulticast>" not in config:
        sys.exit(f"CYCLONEDDS_URI={uri!r} is not the loopback-only configuration")
    low, high = ports(args.domain)
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        pcap = os.path.join(tmp, "sedp.pcapng")
        tshark = subprocess.Popen(
            ["tshark", "-i", "any", "-f", f"udp portrange {low}-{high}", "-w", pcap],
            stderr=subprocess.PIPE, text=True)
        # tshark says "Capturing on ..." once the capture runs.
        line = tshark.stderr.readline()
        while line and "Capturing on" not in line:
            line = tshark.stderr.readline()
        if not line:
            sys.exit("tshark did not start capturing (run as root, or give dumpcap the "
                     "capture capabilities)")
        time.sleep(1.0)  # dumpcap reports before the capture filter is in place
        nodes = [
            subprocess.Popen([args.node, "--domain", str(args.domain), "--seconds",
                              str(args.seconds), "--correction", correction] +
                             (["--namespace", ns] if ns else []),
                             stdout=subprocess.PIPE, text=True)
            for ns, correction in (("", "tf"), ("/other", "pose"))]
        for node in nodes:
            out, _ = node.communicate(timeout=60)
            if node.returncode != 0:
                failures.append(f"tclf_ros2_test_node exited {node.returncode}: {out}")
        time.sleep(0.5)
        tshark.terminate()
        tshark.wait(timeout=30)
        summary = subprocess.run(
            ["tshark", "-r", pcap, "-T", "fields", "-e", "ip.src", "-e", "ip.dst"],
            capture_output=True, text=True, check=True).stdout.split("\n")
        pairs = {tuple(l.split("\t")) for l in summary if l.strip()}
        verbose = subprocess.run(["tshark", "-r", pcap, "-V"], capture_output=True, text=True,
                                 check=True).stdout
    packets = len([l for l in summary if l.strip()])
    print(f"captured {packets} packets in ports {low}-{high}; address pairs: {sorted(pairs)}")
    if packets == 0:
        failures.append("nothing captured")
    if pairs - {("127.0.0.1", "127.0.0.1")}:
        failures.append(f"packets outside loopback: {sorted(pairs)}")
    if "userData: " + "enclave=/;".encode().hex() not in verbose:
        failures.append("no participant announced USER_DATA \"enclave=/;\"")

    endpoints = sedp_endpoints(verbose)
    by_prefix = {}
    for ep in endpoints:
        by_prefix.setdefault(ep["guid_prefix"], {})[(ep["kind"], ep["topic"])] = ep
    if len(by_prefix) != 2:
        failures.append(f"expected the endpoints of 2 participants, got {len(by_prefix)}")
    wanted = {"": expected("", "tf"), "/other": expected("/other", "pose")}
    for prefix, announced in by_prefix.items():
        ns = "/other" if any("/other/" in t for (_, t) in announced) else ""
        want = wanted.pop(ns, None)
        if want is None:
            failures.append(f"a second participant in namespace {ns!r}")
            continue
        for key in sorted(set(want) | set(announced)):
            if key not in announced:
                failures.append(f"[{ns or '/'}] {key} not announced")
                continue
            if key not in want:
                failures.append(f"[{ns or '/'}] {key} announced but not expected")
                continue
            ep = announced[key]
            got = (ep["type"], ep["reliability"], ep["durability"], ep["depth"])
            status = "ok" if got == want[key] and ep["history"] == "KEEP_LAST" else "WRONG"
            print(f"  [{ns or '/'}] {key[0]:6} {key[1]:32} {ep['type']:50} {ep['reliability']:11} "
                  f"{ep['durability']:15} {ep['history']}({ep['depth']})  {status}")
            if status != "ok":
                failures.append(f"[{ns or '/'}] {key}: announced {got}, {ep['history']}; "
                                f"expected {want[key]}, KEEP_LAST")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``ros2 bag info`` and ``ros2 interface show`` verbs (:mod:`hil_tools.cli.ros2`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hil_tools.cli.ros2_graph import (
    Sub,
    VerbError,
)


# ----------------------------------------------------------------------------- bag, interface
def _human(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"


def _stamp(ns: int) -> str:
    t = time.gmtime(ns // 1_000_000_000)
    return (
        f"{time.strftime('%b %e %Y %H:%M:%S', t)}.{(ns // 1_000_000) % 1000:03d} ({ns / 1e9:.9f})"
    )


def bag_info(a: argparse.Namespace) -> int:
    import yaml

    bag = Path(a.bag_path)
    meta_file = bag / "metadata.yaml"
    if not meta_file.is_file():
        raise VerbError(
            f"[ERROR] [rosbag2_storage]: No storage could be initialized from the "
            f"inputs (no metadata.yaml in {bag})"
        )
    meta = yaml.safe_load(meta_file.read_text())["rosbag2_bagfile_information"]
    files = [f["path"] if isinstance(f, dict) else f for f in meta.get("files", [])] or meta.get(
        "relative_file_paths", []
    )
    size = sum((bag / f).stat().st_size for f in files if (bag / f).exists())
    start = int(meta["starting_time"]["nanoseconds_since_epoch"])
    dur = int(meta["duration"]["nanoseconds"])
    topics = meta.get("topics_with_message_count", [])
    pad = " " * 19
    print("")
    print(f"Files:             {files[0] if files else ''}")
    for f in files[1:]:
        print(f"{pad}{f}")
    print(f"Bag size:          {_human(size)}")
    print(f"Storage id:        {meta.get('storage_identifier', '')}")
    print(f"ROS Distro:        {meta.get('ros_distro', 'jazzy')}")
    print(f"Duration:          {dur / 1e9:.9f}s")
    print(f"Start:             {_stamp(start)}")
    print(f"End:               {_stamp(start + dur)}")
    print(f"Messages:          {meta.get('message_count', 0)}")
    for i, t in enumerate(topics):
        md = t["topic_metadata"]
        line = (
            f"Topic: {md['name']} | Type: {md['type']} | Count: {t['message_count']} | "
            f"Serialization Format: {md.get('serialization_format', 'cdr')}"
        )
        print(("Topic information: " if i == 0 else pad) + line)
    print("Service:           0")
    print("Service information: ")
    return 0


def _interface_file(name: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    parts = name.split("/")
    if len(parts) != 3:
        raise VerbError(f"Invalid name '{name}': expected <package>/<msg|srv|action>/<Type>")
    pkg, kind, typ = parts
    try:
        share = Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise VerbError(f"Unknown package '{pkg}'") from None
    f = share / kind / f"{typ}.{kind}"
    if not f.is_file():
        raise VerbError(f"Could not find the interface '{f}'")
    return f


_BUILTIN = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def _expand(name: str, depth: int) -> list[str]:
    out = []
    pkg = name.split("/")[0]
    for line in _interface_file(name).read_text().splitlines():
        out.append("\t" * depth + line)
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        typ = body.split()[0].split("[")[0].split("<")[0]
        if typ in _BUILTIN or "=" in body:
            continue
        full = typ if "/" in typ else f"{pkg}/{typ}"
        if full.count("/") == 1:
            full = full.replace("/", "/msg/")
        if full == "Header" or typ == "Header":
            full = "std_msgs/msg/Header"
        out += _expand(full, depth + 1)
    return out


def interface_show(a: argparse.Namespace) -> int:
    print("\n".join(_expand(a.type, 0)))
    return 0


def add_bag_interface_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    bag = sub.add_parser("bag", help="Various rosbag related sub-commands")
    bs = bag.add_subparsers(dest="verb", metavar="Call `ros2 bag <command> -h`")
    p = bs.add_parser("info", help="Print information about a bag to the screen")
    p.add_argument("bag_path")
    p.set_defaults(func=bag_info)

    itf = sub.add_parser("interface", help="Show information about ROS interfaces")
    its = itf.add_subparsers(dest="verb", metavar="Call `ros2 interface <command> -h`")
    p = its.add_parser("show", help="Output the interface definition")
    p.add_argument("type")
    p.set_defaults(func=interface_show)

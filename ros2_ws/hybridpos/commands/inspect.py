"""`hybridpos inspect BAG`: what a bag holds, first as `ros2 bag info` shows it (file, size, storage, ROS distro,
compression, duration, start, end, messages, per topic type and count), then per topic the stamps, rates and
gaps, the attachments, the metadata and whether the bag was cut.

Start, end and duration are sim time (the log times, DESIGN §3), so they read as 1970 dates, as they do in
`ros2 bag info` for a bag logged on /clock.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from hybridpos import contract
from hybridpos.bagio import BagInfo, open_bag, stamp_gaps

MAX_GAPS_SHOWN = 5
COMPRESSION_NAMES = {"": "none", "zstd": "zstd", "lz4": "lz4"}


def summarize(info: BagInfo) -> dict[str, Any]:
    """The inspect report as plain data (stamps in ns, rates in Hz)."""
    period = info.control_period_ns()
    per_cycle = {t.name for t in contract.PER_CYCLE_TOPICS}
    topics = []
    for t in info.topics.values():
        first, last = (int(t.stamps_ns.min()), int(t.stamps_ns.max())) if t.count else (None, None)
        span_ns = last - first if first is not None and last is not None else 0
        entry: dict[str, Any] = {
            "topic": t.name, "type": t.type_name, "count": t.count, "first_stamp_ns": first,
            "last_stamp_ns": last, "rate_hz": (t.count - 1) * contract.NS_PER_S / span_ns if span_ns else None,
            "serialization_format": info.messages[t.name].message_encoding,
        }
        if t.name in per_cycle and period and t.count > 1:
            entry["gaps"] = [{"before_ns": a, "after_ns": b} for a, b in stamp_gaps(t.stamps_ns, period)]
        topics.append(entry)
    starts = [t["first_stamp_ns"] for t in topics if t["count"]]
    ends = [t["last_stamp_ns"] for t in topics if t["count"]]
    start, end = (min(starts), max(ends)) if starts else (None, None)
    rosbag2 = info.rosbag2()
    return {
        "path": info.path,
        "file_bytes": info.file_bytes,
        "storage_id": rosbag2.get("storage_identifier", "mcap"),
        "ros_distro": rosbag2.get("ros_distro", ""),
        "compression": [COMPRESSION_NAMES.get(c, c) for c in info.chunk_compression],
        "start_ns": start, "end_ns": end, "duration_ns": None if start is None or end is None else end - start,
        "message_count": sum(t["count"] for t in topics),
        "control_period_ns": period,
        "topics": topics,
        "attachments": [{"name": a.name, "media_type": a.media_type, "bytes": len(a.data)}
                        for a in info.attachments.values()],
        "metadata": info.metadata,
        "cut": info.cut,
        "recovered_up_to_ns": info.last_stamp_ns if info.cut else None,
        "cut_reason": info.cut_reason if info.cut else None,
        "recovered_bytes": info.recovered_bytes,
    }


def _s(t_ns: int | None) -> str:
    return "-" if t_ns is None else f"{t_ns / contract.NS_PER_S:.6f}"


def _gaps(gaps: list[dict[str, int]] | None) -> str:
    if gaps is None:
        return "-"
    if not gaps:
        return "none"
    shown = ", ".join(f"{_s(g['before_ns'])}->{_s(g['after_ns'])}" for g in gaps[:MAX_GAPS_SHOWN])
    return f"{len(gaps)}: {shown}" + (" ..." if len(gaps) > MAX_GAPS_SHOWN else "")


def _size(n_bytes: int) -> str:
    """As rosbag2 prints a bag size: B, then KiB, MiB, GiB with one decimal."""
    if n_bytes < 1024:
        return f"{n_bytes} B"
    size = n_bytes / 1024
    for unit in ("KiB", "MiB"):
        if size < 1024:
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} GiB"


def _instant(t_ns: int | None) -> str:
    """A time as `ros2 bag info` prints it: date (UTC here) with milliseconds, then seconds since the epoch."""
    if t_ns is None:
        return "-"
    sec, ns = divmod(t_ns, contract.NS_PER_S)
    return f"{time.strftime('%b %e %Y %H:%M:%S', time.gmtime(sec))}.{ns // 1_000_000:03d} ({t_ns / 1e9:.3f})"


def render(report: dict[str, Any]) -> str:
    """The report as text: the rosbag2 block, a line per topic with stamps, rate and gaps, attachments,
    metadata and the cut status."""
    duration = report["duration_ns"]
    lines = [f"{'Files:':<19}{report['path']}",
             f"{'Bag size:':<19}{_size(report['file_bytes'])}",
             f"{'Storage id:':<19}{report['storage_id']}",
             f"{'ROS Distro:':<19}{report['ros_distro'] or '-'}",
             f"{'Compression:':<19}{', '.join(report['compression']) or '-'} (MCAP chunks)",
             f"{'Duration:':<19}{'-' if duration is None else f'{duration / 1e9:.9f}s'}",
             f"{'Start:':<19}{_instant(report['start_ns'])}",
             f"{'End:':<19}{_instant(report['end_ns'])}",
             f"{'Messages:':<19}{report['message_count']}"]
    for i, t in enumerate(report["topics"]):
        lines.append(f"{'Topic information:' if i == 0 else '':<19}Topic: {t['topic']} | Type: {t['type']} | "
                     f"Count: {t['count']} | Serialization Format: {t['serialization_format']}")
    lines += ["", f"stamps (sim time, s), control period {report['control_period_ns'] or '?'} ns:",
              f"{'topic':<26} {'first_s':>11} {'last_s':>11} {'rate_Hz':>9}  gaps"]
    for t in report["topics"]:
        rate = f"{t['rate_hz']:.1f}" if t["rate_hz"] else "-"
        lines.append(f"{t['topic']:<26} {_s(t['first_stamp_ns']):>11} {_s(t['last_stamp_ns']):>11} {rate:>9}  "
                     f"{_gaps(t.get('gaps'))}")
    lines.append("attachments: " + (", ".join(f"{a['name']} ({a['media_type']}, {a['bytes']} bytes)"
                                             for a in report["attachments"]) or "none"))
    lines.append("metadata: " + (", ".join(f"{k}={v}" for k, v in report["metadata"].items()) or "none"))
    if report["cut"]:
        lines.append(f"CUT: recovered up to {_s(report['recovered_up_to_ns'])} s (byte "
                     f"{report['recovered_bytes']} of {report['file_bytes']}: {report['cut_reason']}); "
                     "the recorder did not close this bag")
    return "\n".join(lines)


def handler(args: argparse.Namespace) -> int:
    report = summarize(open_bag(args.bag))
    print(json.dumps(report, indent=2) if args.json else render(report))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser("inspect", help="show what a bag holds",
                                   description="As `ros2 bag info`: size, storage, ROS distro, compression, "
                                   "duration, start/end, messages and per topic its type and count; then the "
                                   "stamps, rate and gaps per topic, attachments, metadata, whether the bag "
                                   "was cut.")
    parser.add_argument("bag", metavar="BAG", help="an .mcap bag")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=handler)

"""`hybridpos inspect BAG`: topics, counts, stamps, rates, gaps, attachments, metadata, cut status."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hybridpos import contract
from hybridpos.bagio import BagInfo, open_bag, stamp_gaps

MAX_GAPS_SHOWN = 5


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
        }
        if t.name in per_cycle and period and t.count > 1:
            entry["gaps"] = [{"before_ns": a, "after_ns": b} for a, b in stamp_gaps(t.stamps_ns, period)]
        topics.append(entry)
    return {
        "path": info.path,
        "file_bytes": info.file_bytes,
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


def render(report: dict[str, Any]) -> str:
    """The report as text: one line per topic, then attachments, metadata and the cut status."""
    lines = [(f"{report['path']}  ({report['file_bytes']} bytes, control period "
              f"{report['control_period_ns'] or '?'} ns)"),
             f"{'topic':<26} {'type':<38} {'count':>7} {'first_s':>11} {'last_s':>11} {'rate_Hz':>9}  gaps"]
    for t in report["topics"]:
        rate = f"{t['rate_hz']:.1f}" if t["rate_hz"] else "-"
        lines.append(f"{t['topic']:<26} {t['type']:<38} {t['count']:>7} {_s(t['first_stamp_ns']):>11} "
                     f"{_s(t['last_stamp_ns']):>11} {rate:>9}  {_gaps(t.get('gaps'))}")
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
                                   description="Topics with type, count, first/last stamp and rate; stamp "
                                   "gaps on per-cycle topics; attachments; metadata; whether the bag was cut.")
    parser.add_argument("bag", metavar="BAG", help="an .mcap bag")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=handler)

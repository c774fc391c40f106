"""Which topics a recorder writes, and how, for names beyond the contract's (ROS-free).

`hybridpos_recorder --all` or `--topics NAME...` records topics found in the graph: a remapped contract
topic (`/m1/machine/command`: the contract name after a namespace) keeps the contract's QoS and stamp; any
other topic gets the QoS its publishers offer, adapted as rosbag2 does (RELIABLE only if every publisher is,
TRANSIENT_LOCAL only if every publisher is) with a history deep enough for a starved reader, and is logged
at the latest sim-time stamp recorded so far: its own header may be wall time (/rosout's is), and a bag has
one time base. Types outside rosbags' Jazzy store (no message definition for the schema) are refused.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from hybridpos import contract, rosbag2meta
from hybridpos.bagwriter import LATEST_STAMP
from hybridpos.contract import QosSpec, Topic

MIN_DEPTH = 1000


def contract_topic(name: str) -> Topic | None:
    """The contract topic `name` is, directly or under a namespace (its name ends in /<contract name>)."""
    if name in contract.TOPICS_BY_NAME:
        return contract.TOPICS_BY_NAME[name]
    return next((t for t in contract.TOPICS if name.endswith(t.name)), None)


def recorded_topic(name: str, type_name: str, offered: Sequence[QosSpec]) -> Topic:
    """The Topic to record `name` of `type_name` as, given its publishers' QoS (KeyError: unknown type)."""
    rosbag2meta.typestore().fielddefs[type_name]
    known = contract_topic(name)
    if known is not None and known.type_name == type_name:
        return dataclasses.replace(known, name=name)
    qos = QosSpec(reliable=bool(offered) and all(q.reliable for q in offered),
                  depth=max([MIN_DEPTH, *(q.depth for q in offered)]),
                  transient_local=bool(offered) and all(q.transient_local for q in offered))
    return Topic(name, type_name, "", (), per_cycle=False, qos=qos, stamp_offset=LATEST_STAMP)

"""``piezo-openloop reindex BAG``: rebuild the index and metadata of a bag whose recorder
was killed (docs/interfaces.md "CLI contract"; :mod:`piezo_openloop.io.reindex`)."""

from __future__ import annotations

import argparse


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="the bag folder (with its .mcap or .db3 file)")


def handler(args: argparse.Namespace) -> int:
    from piezo_openloop.io.reindex import reindex_bag

    counts = reindex_bag(args.bag)
    print(f"{args.bag}: reindexed, {sum(counts.values())} messages")
    for topic, count in sorted(counts.items()):
        print(f"  {topic:40s} {count:8d}")
    return 0

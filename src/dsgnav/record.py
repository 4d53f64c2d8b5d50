"""dsgnav-record: the rosbag2 (MCAP) recorder (not built yet)."""

import sys


def main(args=None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav-record")
    print("dsgnav-record: not built yet", file=sys.stderr)
    return 2

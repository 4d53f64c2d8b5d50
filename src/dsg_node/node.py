"""ROS 2 adapter for dsg_node (not built yet)."""

import sys


def main(args=None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav-dsg")
    print("dsgnav-dsg: not built yet", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())

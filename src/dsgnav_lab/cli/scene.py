"""`dsgnav scene list|export|plot`: the offices, their ground truth and floor plans."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dsgnav.files import (
    OutputPathError,
    check_output_dir,
    check_output_file,
    replacing,
    write_bytes_atomic,
)
from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import add_generator_arg, parse_generator, parse_scene


def register(root: Any) -> None:
    """`dsgnav scene list|export|plot`."""
    scene = root.add_parser("scene", help="office scenes: list, export, plot")
    scene.set_defaults(func=lambda a: scene.print_help() or 2)
    sub = scene.add_subparsers(title="scene commands", metavar="CMD")
    p = sub.add_parser(
        "list",
        help="the named scenes with floor area, free target-room floor, rooms, objects, places",
    )
    p.add_argument("--json", action="store_true", help="one JSON line per scene")
    add_generator_arg(p)
    p.set_defaults(func=_scene_list)
    p = sub.add_parser("export", help="ground-truth DSG .json, occupancy/esdf .npy, metadata")
    p.add_argument("name", help="office-1..office-7 or gen-<seed>")
    p.add_argument("--out", required=True, help="output folder")
    add_generator_arg(p)
    p.set_defaults(func=_scene_export)
    p = sub.add_parser("plot", help="top-down floor plan PNG")
    p.add_argument("name", help="office-1..office-7 or gen-<seed>")
    p.add_argument("--out", required=True, help="output .png")
    p.add_argument("--no-places", action="store_true", help="leave out the place graph")
    add_generator_arg(p)
    p.set_defaults(func=_scene_plot)


def _scene(name: str, generator: int):
    from sim_node.scene import load_scene

    generator = parse_generator(generator)
    return load_scene(parse_scene(name), generator)


def _scene_list(args: argparse.Namespace) -> int:
    from collections import Counter

    from tqdm import tqdm

    from sim_node.scene import TRAIN_SCENES, load_scene, parse_scene_name
    from sim_node.sim import SimConfig, target_floor_cells

    generator = parse_generator(args.generator)
    radius = SimConfig(generator=generator).robot_radius_m
    rows = []
    for name in tqdm(
        TRAIN_SCENES + ("office-5", "office-6", "office-7"),
        disable=args.json,
        desc="scenes",
        file=sys.stderr,
        leave=False,
    ):
        s, spec = load_scene(name, generator), parse_scene_name(name, generator)
        kinds = Counter(r.kind for r in s.rooms)
        # the free target-room floor: the cells the simulator draws targets from
        target_m2 = len(target_floor_cells(s, radius)) * s.resolution**2
        rows.append(
            {
                "name": name,
                "generator": generator,
                "split": spec.split,
                "paper_area_m2": spec.area_m2,
                "floor_area_m2": round(s.floor_area_m2, 1),
                "target_floor_m2": round(target_m2, 1),
                "target_floor_share": round(target_m2 / s.floor_area_m2, 4),
                "rooms": len(s.rooms),
                "target_rooms": len(s.target_room_ids),
                "objects": len(s.objects),
                "places": len(s.place_xy),
                "room_types": dict(kinds),
            }
        )
    if not args.json:
        print(
            f"office generator version {generator}; target floor = free target-room floor "
            "that targets are drawn from (m2, share of the floor)"
        )
    for r in rows:
        if args.json:
            print(json.dumps(r))
        else:
            err = 100 * (r["floor_area_m2"] / r["paper_area_m2"] - 1)
            print(
                f"{r['name']:9s} {r['split']:5s} {r['floor_area_m2']:7.1f} m2 "
                f"(paper {r['paper_area_m2']:.0f}, {err:+.1f}%)  target floor "
                f"{r['target_floor_m2']:6.1f} m2 ({100 * r['target_floor_share']:4.1f}%)  "
                f"{r['rooms']:3d} rooms "
                f"({r['target_rooms']} target)  {r['objects']:3d} objects  "
                f"{r['places']:4d} places"
            )
    if not args.json:
        print("gen-<seed>: a generated office of 800-1900 m2 for any integer seed")
    return 0


def _scene_export(args: argparse.Namespace) -> int:
    import numpy as np

    out = _checked(check_output_dir, args.out)  # before the scene is built
    s = _scene(args.name, args.generator)
    try:  # each file replaced atomically: a reader sees the old export or the new one
        with replacing(out / f"{s.name}_dsg.json") as tmp:
            s.gt_dsg().save(str(tmp))
        for name, grid in (("occupancy.npy", s.occupancy), ("esdf.npy", s.esdf)):
            with replacing(out / name) as tmp:
                np.save(tmp, grid)
        meta = {
            "scene": s.name,
            "generator": s.generator,
            "resolution": s.resolution,
            "origin": list(s.origin),
            "shape": list(s.esdf.shape),
            "floor_area_m2": s.floor_area_m2,
            "profile_z_m": [0.475, 0.925],
            "dsg": f"{s.name}_dsg.json",
            "convention": "cell [r, c] covers x in [ox + c*res, ox + (c+1)*res), "
            "y in [oy + r*res, oy + (r+1)*res); esdf metres, negative inside",
        }
        write_bytes_atomic(out / "metadata.json", json.dumps(meta, indent=2).encode())
    except OSError as e:
        raise CliError(f"--out: cannot write {out} ({e.strerror or e})") from e
    print(f"wrote {out}/{{{s.name}_dsg.json, occupancy.npy, esdf.npy, metadata.json}}")
    return 0


def _scene_plot(args: argparse.Namespace) -> int:
    from dsgnav_lab.figures.floor_plan import plot_scene

    if not str(args.out).endswith(".png"):
        raise CliError(f"--out {args.out}: expected a .png file name")
    out = _checked(check_output_file, args.out)
    scene = _scene(args.name, args.generator)
    try:
        with replacing(out) as tmp:  # a reader sees the old figure or the new one
            plot_scene(scene, tmp, show_places=not args.no_places)
    except OSError as e:
        raise CliError(f"--out: cannot write {out} ({e.strerror or e})") from e
    print(f"wrote {out}")
    return 0


def _checked(check: Callable[..., Path], path: str) -> Path:
    """--out through `check` (`dsgnav.files`): one line naming the flag when it will not do."""
    try:
        return check(path, what="--out")
    except OutputPathError as e:
        raise CliError(str(e)) from e

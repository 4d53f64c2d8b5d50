"""A simulator scene as dsg_node receives it: its ground-truth DSG and its free space.

On the node graph sim_node publishes a scene's ground-truth DSG as a spark_dsg binary
(`dsg/ground_truth`) and its float32 ESDF slice (`esdf/slice`), and dsg_node reads them
back into a `SceneGraph` and an `EsdfFreeSpace`. The in-process drivers (environment,
benchmarks, figures) take them from here, built the same way, so that they see exactly
what the nodes see. Built once per scene and code version (`dsgnav.cache`), loaded once per
process: callers only read them.
"""

from __future__ import annotations

import functools

import dsg_node
import dsgnav
import sim_node
from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsgnav.cache import disk_cached
from sim_node.layout import GENERATOR_VERSION
from sim_node.scene import load_scene, parse_scene_name


@functools.lru_cache(maxsize=64)
def observation_inputs(
    scene_name: str, generator: int = GENERATOR_VERSION
) -> tuple[SceneGraph, EsdfFreeSpace]:
    """(ground-truth SceneGraph, EsdfFreeSpace) of a scene under an office generator
    version, as the observation builder takes them; ValueError for an unknown scene name
    or version (`sim_node.scene.parse_scene_name`)."""
    spec = parse_scene_name(scene_name, generator)  # an unknown name fails before any cache

    def build() -> tuple[SceneGraph, EsdfFreeSpace]:
        scene = load_scene(scene_name, generator)
        graph = SceneGraph.from_binary(scene.gt_dsg_binary())
        return graph, EsdfFreeSpace(scene.esdf, scene.resolution, scene.origin)

    name = f"{scene_name}.v{spec.generator}"
    code = (sim_node, dsg_node, dsgnav, __file__)
    return disk_cached("observation_inputs", name, build, code=code)

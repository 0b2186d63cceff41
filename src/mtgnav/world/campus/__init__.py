"""Procedural university campuses as semantic maps.

A campus is a few roads (with curbs, crosswalks with ramps and roadside sidewalks, some with a
grass verge) crossing a lawn; buildings (rectangles and L shapes) ringed by sidewalks; plazas; an
occasional pond; lawn paths that join building entrances, plazas and the road sidewalks (straight
and dog-leg, with junctions, loops and dead ends); trees and bushes, many right beside the
paths; and near obstacles on the paved ground (class OBSTACLE): bollards, benches, parked cars and
bikes, fences across dead ends, construction barriers, walled dead-end alleys and walled halls
with columns. Shapes are drawn on boolean layers in map-frame metres and composed once, so a
200 m x 200 m world at 0.1 m takes well under a second.

``generate_campus`` states the stage order: every stage draws from the one random stream in
turn (``draft.Draft``), so the order is part of what a seed means.
"""

from __future__ import annotations

from mtgnav.world.campus.blocks import buildings, halls, plazas, pond
from mtgnav.world.campus.compose import compose, street_furniture
from mtgnav.world.campus.config import MAX_CELLS, MAX_DENSITY, MAX_SIZE_M, CampusConfig
from mtgnav.world.campus.draft import Draft
from mtgnav.world.campus.paths import alleys, clearance, lawn_paths
from mtgnav.world.campus.roads import anchors, crosswalks, layout_roads, road_layer
from mtgnav.world.campus.shapes import Canvas, rectangle_polygon, segment_polygon
from mtgnav.world.grid import SemanticMap

__all__ = [
    "MAX_CELLS",
    "MAX_DENSITY",
    "MAX_SIZE_M",
    "CampusConfig",
    "Canvas",
    "generate_campus",
    "rectangle_polygon",
    "segment_polygon",
]


def generate_campus(cfg: CampusConfig, seed: int) -> SemanticMap:
    """A random university campus as a SemanticMap (origin (0, 0)), deterministic in ``seed``."""
    dft = Draft(cfg, seed)
    roads, junctions = layout_roads(dft)
    codes = road_layer(dft, roads)
    codes, anchor_u = crosswalks(dft, roads, junctions, codes)
    nodes = anchors(dft, roads, anchor_u, codes)
    place, bld = buildings(dft, codes)
    plaza = plazas(dft, place, bld)
    hall_paved, hall_nodes = halls(dft, place)
    pond_poly = pond(dft, place)
    clear, building, water = clearance(dft, codes, bld, plaza.paved + hall_paved, pond_poly)
    lawn, spurs = lawn_paths(dft, clear, nodes + plaza.nodes + hall_nodes, bld)
    alley_walks, alley_spurs = alleys(dft, place, clear, bld, lawn)
    segments, spurs = lawn + alley_walks, spurs + alley_spurs
    cls = compose(dft, codes, building, water, segments, roads, bld, plaza.trees)
    cls = street_furniture(dft, cls, roads, plaza.rects, lawn, spurs)
    return SemanticMap(cls, cfg.resolution, (0.0, 0.0), f"campus-{seed}")
